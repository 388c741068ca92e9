# shellcheck shell=bash
# Helpers sourced by the scripts in this folder: the repository root, the release binary, free
# loopback ports, waiting for HTTP, starting the service for a script, and stopping what a script
# started (by PID, never by name).

ROTSVC_REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
export ROTSVC_REPO

log() { printf '[%s] %s\n' "$(date +%H:%M:%S)" "$*" >&2; }
die() { log "FATAL: $*"; exit 1; }

# Prints the path of the release binary, building it first unless ROTSVC_BIN names one.
release_binary() {
    if [[ -n "${ROTSVC_BIN:-}" ]]; then
        [[ -x "$ROTSVC_BIN" ]] || die "ROTSVC_BIN=$ROTSVC_BIN is not executable"
        printf '%s\n' "$ROTSVC_BIN"
        return
    fi
    log "cargo build --release --locked --bin rotation-service"
    (cd "$ROTSVC_REPO" && cargo build --release --locked --bin rotation-service >&2)
    printf '%s\n' "$ROTSVC_REPO/target/release/rotation-service"
}

# Prints a TCP port that is free on 127.0.0.1 right now (the kernel's pick for port 0).
free_port() {
    python3 -c 'import socket
s = socket.socket()
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1])
s.close()'
}

# wait_http URL [SECONDS [PID]]: waits until URL answers 200; fails early if PID has died.
wait_http() {
    local url=$1 seconds=${2:-30} pid=${3:-} i
    for ((i = 0; i < seconds * 10; i++)); do
        if curl -fsS -o /dev/null --max-time 2 "$url" 2>/dev/null; then
            return 0
        fi
        if [[ -n "$pid" ]] && ! kill -0 "$pid" 2>/dev/null; then
            log "process $pid exited before $url answered"
            return 1
        fi
        sleep 0.1
    done
    log "$url did not answer 200 within ${seconds}s"
    return 1
}

# stop_pid PID [SECONDS]: SIGTERM, wait up to SECONDS (default 40), then SIGKILL. Quiet if gone.
stop_pid() {
    local pid=$1 seconds=${2:-40} i
    [[ -n "$pid" ]] || return 0
    kill -0 "$pid" 2>/dev/null || return 0
    kill -TERM "$pid" 2>/dev/null || true
    for ((i = 0; i < seconds * 10; i++)); do
        kill -0 "$pid" 2>/dev/null || { wait "$pid" 2>/dev/null || true; return 0; }
        sleep 0.1
    done
    log "process $pid still alive after ${seconds}s: SIGKILL"
    kill -KILL "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
}

# start_server READY_PATH [NAME=value ...]: starts the release binary on a free 127.0.0.1 port
# with the given environment (ROTSVC_LOG=warn unless given), its output in $workdir/server.log,
# and waits until READY_PATH answers 200. Sets bin, port, base, workdir and server_pid; on exit
# the server is stopped and $workdir removed.
start_server() {
    local ready=$1
    shift
    bin=$(release_binary)
    port=$(free_port)
    base="http://127.0.0.1:$port"
    workdir=$(mktemp -d)
    server_pid=""
    trap stop_server EXIT INT TERM
    env ROTSVC_LOG=warn "$@" ROTSVC_BIND="127.0.0.1:$port" "$bin" >"$workdir/server.log" 2>&1 &
    server_pid=$!
    wait_http "$base$ready" 30 "$server_pid" || { cat "$workdir/server.log" >&2; exit 1; }
}

# The exit trap of start_server.
# shellcheck disable=SC2317  # run by the trap
stop_server() {
    stop_pid "$server_pid"
    rm -rf "$workdir"
}
