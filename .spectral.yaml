# Spectral lint of openapi/openapi.json (scripts/client-check.sh runs
# `npx --yes @stoplight/spectral-cli@6 lint openapi/openapi.json`): spectral:oas, no errors.
extends: ["spectral:oas"]
rules:
  # utoipa writes a handler's one-sentence doc comment as the operation's `summary`; a
  # `description` repeating it would add nothing. Operations whose doc comment has more than
  # one paragraph do carry a description.
  operation-description: off
