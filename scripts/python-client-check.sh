#!/usr/bin/env bash
# The Python client of clients/python (issue 31) installed as a user installs it and tested
# against the real service:
#
# 1. a venv (.venv-ci/python-client, or PYCLIENT_VENV) with `pip install ./clients/python`
#    (reinstalled each run) and pytest, mypy and scipy,
# 2. `mypy --strict` on the installed package's sources,
# 3. the release binary started on a free 127.0.0.1 port (stopped on exit) and
#    `pytest clients/python/tests` against it (ROTSVC_URL).
#
#   ROTSVC_BIN (a built binary; default: cargo build --release)   PYCLIENT_VENV
#   ROTSVC_TUM_DIR (default tests/data/tum)   PYTEST_ARGS (extra pytest arguments)
set -euo pipefail
# shellcheck source=scripts/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

venv="${PYCLIENT_VENV:-$ROTSVC_REPO/.venv-ci/python-client}"
pkg="$ROTSVC_REPO/clients/python"
if [[ ! -x "$venv/bin/pytest" ]]; then
    log "creating $venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check \
        "pytest>=7" "mypy>=1.8" "scipy>=1.11"
fi
log "pip install ./clients/python"
# A copy, so that the build leaves nothing in the work tree (build/, *.egg-info).
src=$(mktemp -d)
trap 'rm -rf "$src"' EXIT
cp -r "$pkg/." "$src/"
rm -rf "$src/build" "$src"/src/*.egg-info
"$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall "$src" \
    || die "pip install ./clients/python failed"
rm -rf "$src"
trap - EXIT

log "mypy --strict rotation_service"
(cd "$pkg" && "$venv/bin/mypy" --strict --cache-dir "$venv/.mypy_cache" src/rotation_service)

start_server /readyz
log "server pid $server_pid on $base"
# The tests import the installed package, not the sources next to them.
set +e
(cd "$pkg/tests" && ROTSVC_URL="$base" "$venv/bin/python" -m pytest -p no:cacheprovider \
    -q -o addopts="" ${PYTEST_ARGS:-} .)
rc=$?
set -e
if [[ $rc -eq 5 ]]; then
    die "pytest collected no tests"
fi
[[ $rc -eq 0 ]] || die "the Python client tests failed (pytest exit $rc)"
kill -0 "$server_pid" 2>/dev/null || die "the server died"
if grep -qi 'panic' "$workdir/server.log"; then
    grep -i -A3 'panic' "$workdir/server.log" | head -20 >&2
    die "the server panicked"
fi
log "python client check passed"
