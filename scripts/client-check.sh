#!/usr/bin/env bash
# A generated client works against the real service without hand-fixes (issue 14):
#
# 1. installs openapi-python-client 0.29.1 and jsonschema into a venv (.venv-ci/client),
# 2. starts the release binary on a free 127.0.0.1 port (stopped on exit),
# 3. generates the Python client from the served /openapi.json and runs
#    scripts/client_check.py through it (typed calls, and jsonschema checks of the schemas),
# 4. lints the committed spec with Redocly (redocly.yaml) and Spectral (.spectral.yaml).
#
#   ROTSVC_BIN (a built binary; default: cargo build --release)   CLIENT_VENV   SKIP_LINT=1
set -euo pipefail
# shellcheck source=scripts/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

venv="${CLIENT_VENV:-$ROTSVC_REPO/.venv-ci/client}"
if [[ ! -x "$venv/bin/openapi-python-client" ]]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check \
        "openapi-python-client==0.29.1" "jsonschema>=4.18"
fi

# A fresh API key for this run: the client authenticates with the bearer scheme of the spec.
key=$(python3 -c 'import secrets; print(secrets.token_hex(16))')
start_server /readyz ROTSVC_API_KEYS="$key"
log "server pid $server_pid on $base"

curl -fsS "$base/openapi.json" -o "$workdir/openapi.json"
cmp "$workdir/openapi.json" "$ROTSVC_REPO/openapi/openapi.json" \
    || die "the served /openapi.json differs from openapi/openapi.json"

log "openapi-python-client generate --url $base/openapi.json"
(cd "$workdir" && "$venv/bin/openapi-python-client" generate --url "$base/openapi.json" \
    --meta none --output-path rotation_service_client \
    --config "$ROTSVC_REPO/scripts/openapi-python-client.yaml" >"$workdir/generate.log" 2>&1) \
    || { cat "$workdir/generate.log" >&2; die "the client could not be generated"; }
if grep -q "WARNING" "$workdir/generate.log"; then
    cat "$workdir/generate.log" >&2
    die "the generator warned: a part of the spec is not usable by a generated client"
fi

CLIENT_CHECK_KEY=$key PYTHONPATH="$workdir" "$venv/bin/python" "$ROTSVC_REPO/scripts/client_check.py" \
    "$base" "$workdir/openapi.json"

if [[ "${SKIP_LINT:-0}" != 1 ]]; then
    if ! command -v npx >/dev/null; then
        log "installing nodejs and npm for the linters"
        (apt-get update -qq && apt-get install -y -qq nodejs npm) >"$workdir/apt.log" 2>&1 \
            || { cat "$workdir/apt.log" >&2; die "npx is missing and nodejs could not be installed"; }
    fi
    log "redocly lint"
    (cd "$ROTSVC_REPO" && npx --yes @redocly/cli@2.77.0 lint --config redocly.yaml openapi/openapi.json)
    log "spectral lint"
    (cd "$ROTSVC_REPO" && npx --yes @stoplight/spectral-cli@6 lint --ruleset .spectral.yaml \
        --fail-severity error openapi/openapi.json)
fi

kill -0 "$server_pid" 2>/dev/null || die "the server died"
if grep -qi 'panic' "$workdir/server.log"; then
    grep -i -A3 'panic' "$workdir/server.log" | head -20 >&2
    die "the server panicked"
fi
log "client check passed"
