#!/usr/bin/env bash
# Runs each cargo-fuzz target for a bounded time (FUZZ_SECONDS, default 30) in turn.
# Runs every target; exits non-zero if any of them found a crash (the input is left in fuzz/artifacts/<target>/).
# Usage: scripts/fuzz.sh [target ...]    (default: all targets)
set -euo pipefail
cd "$(dirname "$0")/.."

SECONDS_PER_TARGET="${FUZZ_SECONDS:-30}"
TARGETS=("$@")
if [ ${#TARGETS[@]} -eq 0 ]; then
    TARGETS=(distances_request convert_request geometry multipart_npy)
fi

# Build everything first, so the time budget goes to fuzzing.
(cd fuzz && cargo +nightly fuzz build)

status=0
for t in "${TARGETS[@]}"; do
    mkdir -p "fuzz/corpus/$t" "fuzz/artifacts/$t"
    seeds=()
    [ -d "fuzz/seeds/$t" ] && seeds=("seeds/$t")
    echo "=== fuzz $t for ${SECONDS_PER_TARGET}s ==="
    if ! (cd fuzz && cargo +nightly fuzz run "$t" "corpus/$t" "${seeds[@]}" -- \
            -max_total_time="$SECONDS_PER_TARGET" -rss_limit_mb=2048 -print_final_stats=1); then
        echo "!!! $t: crash or failure; see fuzz/artifacts/$t/" >&2
        status=1
    fi
done
exit $status
