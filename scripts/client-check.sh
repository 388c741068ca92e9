#!/usr/bin/env bash
# A generated client works against the real service without hand-fixes (issue 14):
#
# 1. installs openapi-python-client 0.29.1 and jsonschema into a venv (.venv-ci/client),
# 2. starts the release binary on a free 127.0.0.1 port (stopped on exit),
# 3. generates the Python client from the served /openapi.json under every --meta (none,
#    poetry, setup, pdm, uv), imports every generated module and runs scripts/client_check.py
#    through each (typed calls, and jsonschema checks of the schemas),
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

# Every --meta the generator offers: the package is the output directory itself under `none`
# and a folder of the project directory under the others; the config's hook must work in both.
# Each generated client must import every module and pass client_check.py.
metas=(none poetry setup pdm uv)
for meta in "${metas[@]}"; do
    if [[ $meta == none ]]; then
        out="$workdir/meta-none/rotation_service_client"
        pythonpath="$workdir/meta-none"
    else
        out="$workdir/meta-$meta"
        pythonpath="$out"
    fi
    mkdir -p "$(dirname "$out")"
    log "openapi-python-client generate --meta $meta --url $base/openapi.json"
    "$venv/bin/openapi-python-client" generate --url "$base/openapi.json" --meta "$meta" \
        --output-path "$out" --config "$ROTSVC_REPO/scripts/openapi-python-client.yaml" \
        >"$workdir/generate-$meta.log" 2>&1 \
        || { cat "$workdir/generate-$meta.log" >&2; die "--meta $meta: the client could not be generated"; }
    if grep -q "WARNING" "$workdir/generate-$meta.log"; then
        cat "$workdir/generate-$meta.log" >&2
        die "--meta $meta: the generator warned: a part of the spec is not usable by a generated client"
    fi
    PYTHONPATH="$pythonpath" "$venv/bin/python" - "$meta" <<'PY' || die "--meta $meta: a generated module does not import"
import importlib, pkgutil, sys
import rotation_service_client as pkg
names = [m.name for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + ".")]
for name in names:
    importlib.import_module(name)
print(f"--meta {sys.argv[1]}: all {len(names)} modules import")
PY
    CLIENT_CHECK_KEY=$key PYTHONPATH="$pythonpath" "$venv/bin/python" \
        "$ROTSVC_REPO/scripts/client_check.py" "$base" "$workdir/openapi.json" \
        || die "--meta $meta: the client check failed"
done

# Whether the served spec still needs the config's post-hook (see the yaml): a generation
# without it either imports (the hook can go) or does not (it stays). Informational only.
sed '/^post_hooks:/,$d' "$ROTSVC_REPO/scripts/openapi-python-client.yaml" >"$workdir/no-hook.yaml"
echo "post_hooks: []" >>"$workdir/no-hook.yaml"
"$venv/bin/openapi-python-client" generate --url "$base/openapi.json" --meta none \
    --output-path "$workdir/no-hook/rotation_service_client" --config "$workdir/no-hook.yaml" \
    >"$workdir/generate-no-hook.log" 2>&1 || true
if PYTHONPATH="$workdir/no-hook" "$venv/bin/python" -c \
    'import rotation_service_client.api.distances.distances' 2>/dev/null; then
    log "note: the spec now generates cleanly without the post-hook; it can be removed"
else
    log "note: without the post-hook the generated client still fails to import (hook needed)"
fi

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
