#!/usr/bin/env bash
# Two release instances behind nginx on 127.0.0.1, a paced mixed load through nginx
# (scripts/lb_load.py: 2000 requests over ~20 s), SIGTERM to instance A half-way: no request may
# fail (status >= 500 or a connection error), and a large request sent straight to A just before
# the SIGTERM must still get its 200 (A drains in-flight work). Passive health only: nginx retries a request on the
# other instance after a connection error, a timeout or a 503 (shedding, or a draining instance).
#
#   LB_REQUESTS (2000)  LB_SECONDS (20)  LB_THREADS (4)  ROTSVC_BIN (prebuilt binary)
#
# nginx runs from its own config in a temp dir (`nginx -c FILE -p DIR`, daemon off), never the
# system one. Everything started here is stopped on exit.
set -euo pipefail
# shellcheck source=scripts/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

if ! command -v nginx >/dev/null 2>&1 && [[ ! -x /usr/sbin/nginx ]]; then
    log "installing nginx"
    DEBIAN_FRONTEND=noninteractive apt-get install -y nginx >/dev/null \
        || { apt-get update >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y nginx >/dev/null; }
fi
nginx_bin=$(command -v nginx || echo /usr/sbin/nginx)

bin=$(release_binary)
dir=$(mktemp -d)
mkdir -p "$dir/tmp" "$dir/logs"
pid_a="" pid_b="" pid_nginx=""
# shellcheck disable=SC2317  # run by the trap below
cleanup() {
    stop_pid "$pid_nginx" 10
    stop_pid "$pid_a"
    stop_pid "$pid_b"
    rm -rf "$dir"
}
trap cleanup EXIT INT TERM

port_a=$(free_port)
port_b=$(free_port)
while [[ "$port_b" == "$port_a" ]]; do port_b=$(free_port); done
port_c=$(free_port)
while [[ "$port_c" == "$port_a" || "$port_c" == "$port_b" ]]; do port_c=$(free_port); done

ROTSVC_BIND=127.0.0.1:$port_a "$bin" >"$dir/logs/a.log" 2>&1 &
pid_a=$!
ROTSVC_BIND=127.0.0.1:$port_b "$bin" >"$dir/logs/b.log" 2>&1 &
pid_b=$!
wait_http "http://127.0.0.1:$port_a/readyz" 30 "$pid_a"
wait_http "http://127.0.0.1:$port_b/readyz" 30 "$pid_b"

# As root, nginx runs its worker as an unprivileged user: that user must be able to write the
# temp folders (request bodies and upstream answers larger than the buffers go to files there).
user_line=""
if [[ $EUID -eq 0 ]]; then
    user_line="user nobody nogroup;"
    chmod 0755 "$dir"
    chown -R nobody:nogroup "$dir/tmp"
fi

cat >"$dir/nginx.conf" <<CONF
$user_line
worker_processes 1;
daemon off;
pid $dir/nginx.pid;
error_log $dir/logs/error.log warn;
events { worker_connections 512; }
http {
    log_format lb '\$status \$upstream_addr \$upstream_status \$request_time "\$request"';
    access_log $dir/logs/access.log lb;
    client_body_temp_path $dir/tmp/body;
    proxy_temp_path $dir/tmp/proxy;
    fastcgi_temp_path $dir/tmp/fastcgi;
    uwsgi_temp_path $dir/tmp/uwsgi;
    scgi_temp_path $dir/tmp/scgi;
    # The service's own body limit (256 MiB) answers 413 with a problem body; nginx must not
    # answer first with its own.
    client_max_body_size 256m;
    upstream rotsvc {
        server 127.0.0.1:$port_a max_fails=1 fail_timeout=10s;
        server 127.0.0.1:$port_b max_fails=1 fail_timeout=10s;
        keepalive 16;
    }
    server {
        listen 127.0.0.1:$port_c;
        location / {
            proxy_pass http://rotsvc;
            proxy_http_version 1.1;
            proxy_set_header Connection "";
            proxy_connect_timeout 2s;
            proxy_read_timeout 130s;
            # Every POST of this service is a pure computation (no state changes), so it is safe
            # to retry on the other instance: non_idempotent lets nginx do so when a reused
            # keep-alive connection to a draining instance is closed under it.
            proxy_next_upstream error timeout http_503 non_idempotent;
            proxy_next_upstream_tries 2;
        }
    }
}
CONF
"$nginx_bin" -t -q -c "$dir/nginx.conf" -p "$dir" 2>/dev/null || "$nginx_bin" -t -c "$dir/nginx.conf" -p "$dir"
"$nginx_bin" -c "$dir/nginx.conf" -p "$dir" &
pid_nginx=$!
wait_http "http://127.0.0.1:$port_c/healthz" 10 "$pid_nginx"
log "A pid $pid_a :$port_a, B pid $pid_b :$port_b, nginx pid $pid_nginx :$port_c"

status=0
python3 "$ROTSVC_REPO/scripts/lb_load.py" --port "$port_c" --kill-pid "$pid_a" --drain-port "$port_a" \
    --requests "${LB_REQUESTS:-2000}" --seconds "${LB_SECONDS:-20}" \
    --threads "${LB_THREADS:-4}" || status=$?

# Instance A must have drained and exited by itself, with success.
a_rc=""
for ((i = 0; i < 400; i++)); do
    if ! kill -0 "$pid_a" 2>/dev/null; then
        wait "$pid_a" && a_rc=0 || a_rc=$?
        pid_a=""
        break
    fi
    sleep 0.1
done
if [[ -z "$a_rc" ]]; then
    log "instance A still running 40 s after SIGTERM"
    status=1
elif [[ "$a_rc" != 0 ]]; then
    log "instance A exited with $a_rc after SIGTERM"
    status=1
else
    log "instance A drained and exited 0"
fi
kill -0 "$pid_b" 2>/dev/null || { log "instance B died"; status=1; }

# Who served what (upstream_addr per request; "x, y" means nginx retried on the other).
awk -v a="127.0.0.1:$port_a" -v b="127.0.0.1:$port_b" '
    { addr = $2 }
    addr ~ /,/ { retried++ ; next }
    addr == a { na++ } addr == b { nb++ }
    END { printf "nginx access log: A served %d, B served %d, retried on the other %d\n", na, nb, retried }
' "$dir/logs/access.log"
grep -E '\[(error|crit|alert|emerg)\]' "$dir/logs/error.log" | sed 's/^/nginx error log: /' | head -8 || true
grep -E 'shutdown|stopped|grace' "$dir/logs/a.log" | sed 's/^/instance A: /' | tail -3 || true
exit "$status"
