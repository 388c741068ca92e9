#!/usr/bin/env bash
# Image smoke test without pulling any base image: build the static binary on the host, wrap it
# in a FROM-scratch image (deploy/Containerfile, same runtime as the Dockerfile's last stage) with
# buildah, run it with podman (runc, host network, bound to 127.0.0.1:<free port>, read-only root,
# no capabilities) and check:
#   - the entrypoint serves /healthz, /readyz and a POST /v1/distances;
#   - the process runs as uid/gid 65532 (podman top, podman inspect, /proc/PID/status);
#   - the image's HEALTHCHECK (`podman healthcheck run`): PENDING while the binary has no
#     `healthcheck` subcommand (SMOKE_REQUIRE_HEALTHCHECK=1 makes that a failure);
#   - `podman stop` (SIGTERM) ends it with exit code 0.
# The container and the image are removed at the end, whatever happened.
# SMOKE_STATIC_BIN=path uses a static binary built elsewhere instead of building this checkout.
set -euo pipefail
# shellcheck source=scripts/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

target=x86_64-unknown-linux-gnu
tag="localhost/rotation-service:smoke-$$"
name="rotsvc-smoke-$$"

need=()
command -v podman >/dev/null 2>&1 || need+=(podman)
command -v buildah >/dev/null 2>&1 || need+=(buildah)
command -v runc >/dev/null 2>&1 || need+=(runc)
if ((${#need[@]})); then
    log "installing ${need[*]}"
    DEBIAN_FRONTEND=noninteractive apt-get install -y "${need[@]}" >/dev/null \
        || { apt-get update >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y "${need[@]}" >/dev/null; }
fi

rustup target list --installed 2>/dev/null | grep -qx "$target" \
    || die "rust target $target is not installed (rustup target list --installed)"

if [[ -n "${SMOKE_STATIC_BIN:-}" ]]; then
    bin=$SMOKE_STATIC_BIN
    log "using the prebuilt binary $bin"
else
    log "static build: RUSTFLAGS=-C target-feature=+crt-static cargo build --release --target $target"
    (cd "$ROTSVC_REPO" && RUSTFLAGS="-C target-feature=+crt-static" \
        cargo build --release --locked --target "$target" --bin rotation-service >&2)
    bin="$ROTSVC_REPO/target/$target/release/rotation-service"
fi

ctx=$(mktemp -d)
failures=0
pending=()
fail() { log "FAIL: $*"; failures=$((failures + 1)); }
ok() { log "ok: $*"; }
cleanup() {
    podman rm -f -t 5 "$name" >/dev/null 2>&1 || true
    podman rmi -f "$tag" >/dev/null 2>&1 || true
    rm -rf "$ctx"
}
trap cleanup EXIT INT TERM

# The build context is only the binary, stripped.
cp "$bin" "$ctx/rotation-service"
strip --strip-all "$ctx/rotation-service"
if readelf -d "$ctx/rotation-service" | grep NEEDED >/dev/null \
    || readelf -l "$ctx/rotation-service" | grep INTERP >/dev/null; then
    die "$bin is dynamically linked"
fi
ok "static binary (no NEEDED, no INTERP; file: $(file -b "$ctx/rotation-service" 2>/dev/null | grep -oE 'static(-pie)? linked|statically linked' || echo n/a)), $(du -h "$ctx/rotation-service" | cut -f1) stripped"

# Docker format: the OCI image config has no HEALTHCHECK.
buildah bud --quiet --format docker --layers=false -f "$ROTSVC_REPO/deploy/Containerfile" -t "$tag" "$ctx" >/dev/null
ok "image $tag built ($(podman image inspect "$tag" --format '{{.Size}}') bytes)"
if [[ "$(podman image inspect "$tag" --format '{{.Config.User}}')" == "65532:65532" ]]; then
    ok "image USER 65532:65532"
else
    fail "image USER is not 65532:65532"
fi

port=$(free_port)
# Periodic health checks need systemd timers, absent here: podman logs an error for them and
# carries on; `podman healthcheck run` below runs the check by hand.
podman --runtime runc run -d --name "$name" \
    --ulimit nofile=1024:1024 --ulimit nproc=1024:1024 \
    --network=host --read-only --cap-drop=ALL --security-opt no-new-privileges \
    -e ROTSVC_BIND="127.0.0.1:$port" "$tag" >/dev/null 2>"$ctx/run.err" \
    || { cat "$ctx/run.err" >&2; die "podman run failed"; }
base="http://127.0.0.1:$port"
if ! wait_http "$base/healthz" 30; then
    podman logs "$name" >&2 || true
    die "the container does not answer on $base"
fi
ok "entrypoint serves GET /healthz: $(curl -fsS "$base/healthz")"
if [[ "$(curl -s -o /dev/null -w '%{http_code}' "$base/readyz")" == 200 ]]; then
    ok "GET /readyz 200"
else
    fail "GET /readyz"
fi

body='{"a":{"quaternions":[[1,0,0,0]]},"b":{"matrices":[[[1,0,0],[0,0,-1],[0,1,0]]]},"metrics":["geodesic","frobenius"]}'
resp=$(curl -sS -w '\n%{http_code}' -H 'Content-Type: application/json' -d "$body" "$base/v1/distances")
code=${resp##*$'\n'}
json=${resp%$'\n'*}
if [[ "$code" == 200 ]] && python3 -c 'import json,math,sys
v = json.loads(sys.argv[1])
assert abs(v["distances"]["geodesic"][0] - math.pi / 2) < 1e-12, v
assert abs(v["distances"]["frobenius"][0] - 2) < 1e-12, v' "$json"; then
    ok "POST /v1/distances 200: $json"
else
    fail "POST /v1/distances: $code $json"
fi

read -r user group huser < <(podman top "$name" user group huser | awk 'NR == 2 {print $1, $2, $3}')
if [[ "$user:$group" == "65532:65532" && "$huser" == 65532 ]]; then
    ok "podman top: user $user group $group, host user $huser"
else
    fail "podman top: user $user group $group host user $huser"
fi
host_pid=$(podman inspect "$name" --format '{{.State.Pid}}')
uids=$(awk '/^Uid:/ {print $2, $3, $4, $5}' "/proc/$host_pid/status")
caps=$(awk '/^CapEff:/ {print $2}' "/proc/$host_pid/status")
if [[ "$uids" == "65532 65532 65532 65532" && "$caps" == 0000000000000000 ]]; then
    ok "/proc/$host_pid/status: Uid $uids, CapEff $caps"
else
    fail "/proc/$host_pid/status: Uid $uids, CapEff $caps"
fi

hc_out=$(podman healthcheck run "$name" 2>&1) && hc_rc=0 || hc_rc=$?
if [[ $hc_rc -eq 0 ]]; then
    ok "podman healthcheck run: healthy"
else
    log_json=$(podman inspect "$name" --format '{{json .State.Health}}' 2>/dev/null || true)
    if grep -q "unexpected argument 'healthcheck'" <<<"$log_json"; then
        pending+=("HEALTHCHECK: the binary has no 'healthcheck' subcommand yet (podman healthcheck run: $hc_out)")
        log "PENDING: podman healthcheck run -> $hc_out: the binary has no 'healthcheck' subcommand yet"
        [[ "${SMOKE_REQUIRE_HEALTHCHECK:-0}" == 1 ]] && fail "healthcheck subcommand required"
    else
        fail "podman healthcheck run -> $hc_out ($log_json)"
    fi
fi

podman stop -t 35 "$name" >/dev/null 2>&1 || true
exit_code=$(podman inspect "$name" --format '{{.State.ExitCode}}')
if [[ "$exit_code" == 0 ]]; then
    ok "podman stop (SIGTERM): exit code 0"
else
    fail "exit code after SIGTERM: $exit_code"
fi
if podman logs "$name" 2>&1 | grep '"message":"stopped' >/dev/null; then
    ok "the service logged that it stopped (graceful shutdown)"
else
    fail "no 'stopped' in the logs"
fi

for p in "${pending[@]}"; do log "pending: $p"; done
if ((failures)); then
    log "image smoke: $failures failure(s)"
    exit 1
fi
log "image smoke: PASS${pending:+ (${#pending[@]} pending)}"
