# Redocly CLI lint of openapi/openapi.json (scripts/client-check.sh runs
# `npx --yes @redocly/cli@2.77.0 lint openapi/openapi.json`): the recommended rules, 0 errors.
extends:
  - recommended
rules:
  # Kept as warnings, 4 of them: GET /healthz, /readyz, /metrics and /openapi.json take no
  # parameters, no body and no credentials, so no client error (4xx) is possible; /readyz
  # documents its 503. Declaring a 4xx the server never sends would mislead clients.
  operation-4xx-response: warn
