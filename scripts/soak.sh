#!/usr/bin/env bash
# Soak: a bounded mixed load (scripts/soak.py) against a release binary on 127.0.0.1.
#
#   SOAK_SECONDS   run length (default 60)
#   SOAK_THREADS   client threads (default 4)
#   SOAK_BODY_LIMIT  the server's lowered ROTSVC_BODY_LIMIT, for the 413 case (default 1 MiB)
#   SOAK_JSON      write the figures to this file as JSON as well
#   ROTSVC_BIN     use this binary instead of building target/release/rotation-service
#
# Exit status: soak.py's (0 = every answer as expected and RSS stable after warm-up).
set -euo pipefail
# shellcheck source=scripts/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

seconds=${SOAK_SECONDS:-60}
threads=${SOAK_THREADS:-4}
body_limit=${SOAK_BODY_LIMIT:-1048576}

start_server /healthz ROTSVC_BODY_LIMIT="$body_limit"
log "server pid $server_pid on $base, body limit $body_limit; soak ${seconds}s x $threads threads"

status=0
python3 "$ROTSVC_REPO/scripts/soak.py" --base "$base" --pid "$server_pid" \
    --seconds "$seconds" --threads "$threads" --body-limit "$body_limit" \
    ${SOAK_JSON:+--json-out "$SOAK_JSON"} || status=$?

if ! kill -0 "$server_pid" 2>/dev/null; then
    log "the server died during the soak"
    status=1
fi
if grep -qiE 'panic|ERROR' "$workdir/server.log"; then
    log "server log has errors or panics:"
    grep -iE 'panic|ERROR' "$workdir/server.log" | head -20 >&2
    status=1
fi
exit "$status"
