#!/usr/bin/env bash
# Seeds fuzz/corpus/front/ with the fixture shaders (once) and runs the `front` target on one
# core for SECONDS (default 1800). Crashes land in fuzz/artifacts/front/, caught naga panics in
# fuzz/internal/, libFuzzer's log in fuzz/front.log. Needs cargo-fuzz (`cargo install cargo-fuzz`);
# on a stable toolchain RUSTC_BOOTSTRAP=1 lets it pass its nightly flags.
set -euo pipefail
cd "$(dirname "$0")"
secs="${1:-1800}"
corpus=corpus/front
if [ ! -d "$corpus" ]; then
    mkdir -p "$corpus"
    for d in ../fixtures/programs ../shaders ../fixtures/lint; do
        find "$d" -type f \( -name '*.vert' -o -name '*.frag' -o -name '*.vs' -o -name '*.fs' -o -name '*.wgsl' \) \
            | sort | while read -r f; do
                name="$(echo "${f#../}" | tr '/' '_')"
                cp "$f" "$corpus/$name"
            done
    done
fi
export RUSTC_BOOTSTRAP=1
cargo fuzz build front
# -fork=1 with -ignore_crashes: one worker process (one core) that keeps going after a crash
# and saves each crashing input; -max_len leaves room for deep nesting and long chains.
cargo fuzz run front "$corpus" -- \
    -fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1 \
    -max_total_time="$secs" -timeout=10 -rss_limit_mb=4096 -max_len=65536 \
    -dict=shader.dict -print_final_stats=1 2>&1 | tee front.log
