#!/usr/bin/env bash
# Property-based API testing of the served OpenAPI document with Schemathesis, against a release
# binary on 127.0.0.1. Fixed seed and bounded examples (well under 5 minutes on 2 cores).
#
#   ST_SEED (20260101)  ST_MAX_EXAMPLES (100 per operation)  ST_TIMEOUT (290 s hard stop)
#   ST_CHECKS (every check)  ST_MODE (all: positive and negative data)  ST_WORKERS (2)
#   ST_REPORT_DIR (report folder; default a temp dir, removed on exit)  ROTSVC_BIN
#   ST_EXTRA_ARGS (more `schemathesis run` arguments, split on spaces)
#   ST_CONFIG (a schemathesis.toml, e.g. to let positive_data_acceptance expect 422 as well)
#
# Schemathesis lives in .venv-ci/schemathesis (git-ignored). Exit status: Schemathesis's (non-zero
# when any check failed).
set -euo pipefail
# shellcheck source=scripts/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

venv="${VENV_DIR:-$ROTSVC_REPO/.venv-ci/schemathesis}"
st_version="${SCHEMATHESIS_VERSION:-4.32.5}"
if [[ ! -x "$venv/bin/schemathesis" ]]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check "schemathesis==$st_version"
fi

# With an API key, as the spec's bearer scheme says: schemathesis sends it, and checks that /v1
# refuses requests without it (401) while the public operations answer.
api_key=$(python3 -c 'import secrets; print(secrets.token_hex(16))')
start_server /openapi.json ROTSVC_API_KEYS="$api_key"
report_dir=${ST_REPORT_DIR:-$workdir/report}
mkdir -p "$report_dir"
log "server pid $server_pid on 127.0.0.1:$port; schemathesis $("$venv/bin/schemathesis" --version | awk '{print $NF}')"

read -r -a extra_args <<<"${ST_EXTRA_ARGS:-}"
status=0
config_args=()
[[ -n "${ST_CONFIG:-}" ]] && config_args=(--config-file "$ST_CONFIG")
# Every check runs by default; `--checks` on the command line would override the per-operation
# settings of the config file (schemathesis.toml), so it is passed only when ST_CHECKS is set.
checks_args=()
[[ -n "${ST_CHECKS:-}" ]] && checks_args=(--checks "$ST_CHECKS")
timeout --signal=INT --kill-after=10 "${ST_TIMEOUT:-290}" \
    "$venv/bin/schemathesis" "${config_args[@]}" run "http://127.0.0.1:$port/openapi.json" \
    --header "Authorization: Bearer $api_key" \
    "${checks_args[@]}" \
    --mode "${ST_MODE:-all}" \
    --phases examples,coverage,fuzzing \
    --max-examples "${ST_MAX_EXAMPLES:-100}" \
    --seed "${ST_SEED:-20260101}" \
    --generation-database none \
    --workers "${ST_WORKERS:-2}" \
    --request-timeout 30 \
    --continue-on-failure \
    --no-color \
    --report junit,ndjson --report-dir "$report_dir" \
    "${extra_args[@]}" || status=$?

if [[ $status -ne 0 ]]; then
    for f in "$report_dir"/*.ndjson; do
        [[ -f "$f" ]] && python3 "$ROTSVC_REPO/scripts/schemathesis_summary.py" "$f"
    done
fi

kill -0 "$server_pid" 2>/dev/null || { log "the server died under Schemathesis"; status=1; }
if grep -qi 'panic' "$workdir/server.log"; then
    log "server panicked:"
    grep -i -A3 'panic' "$workdir/server.log" | head -20 >&2
    status=1
fi
exit "$status"
