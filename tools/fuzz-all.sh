#!/usr/bin/env bash
# Runs every cargo-fuzz target for SECONDS each (default 120) and copies any input that broke a parser to
# tests/data/fuzz/<target>-<hash>, where `cargo test` replays it. Needs a nightly toolchain and cargo-fuzz.
# Usage: tools/fuzz-all.sh [SECONDS] [TARGET...]
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
seconds="${1:-120}"
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    mapfile -t targets < <(cargo +nightly fuzz list)
fi
found=0
for t in "${targets[@]}"; do
    echo "== $t: ${seconds} s"
    if ! cargo +nightly fuzz run "$t" -- -max_total_time="$seconds" -rss_limit_mb=2048 >"/tmp/fuzz-$t.log" 2>&1; then
        echo "   $t found a failure (log: /tmp/fuzz-$t.log)"
        found=1
    fi
    grep -E '^#[0-9]+.*DONE|^Done' "/tmp/fuzz-$t.log" | tail -1 || true
    for a in artifacts/"$t"/*; do
        [ -f "$a" ] || continue
        cp "$a" "../tests/data/fuzz/$t-$(basename "$a")"
        echo "   kept $(basename "$a")"
    done
done
exit "$found"
