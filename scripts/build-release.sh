#!/usr/bin/env bash
# Builds the two binaries as they are shipped and measured, into one folder (default target/dist):
#   shadecheck       the commands that need no renderer: profile `release-lto` (whole-program
#                    LTO), and on x86-64 GNU/Linux linked statically, so no dynamic loader runs at
#                    its start (both measured with scripts/bench-front.sh)
#   shadecheck-wgpu  every command; `--release`, dynamically linked (wgpu loads the Vulkan or GL
#                    driver at run time, which a statically linked program cannot)
# `shadecheck` runs the drawing commands in the `shadecheck-wgpu` beside it: keep them together.
# The first run builds the dependencies for the `release-lto` profile (minutes).
# Usage: scripts/build-release.sh [DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
dist="${1:-target/dist}"
static=()
if [ "$(uname -s)-$(uname -m)" = "Linux-x86_64" ] && ldd --version 2>&1 | grep -qi "glibc\|gnu libc"; then
    static=(-- -C target-feature=+crt-static -C relocation-model=static)
fi
# `cargo rustc` passes the flags to the binary's own crate only: the library and the
# dependencies are compiled as for any build of the profile.
cargo rustc --profile release-lto --bin shadecheck "${static[@]}"
cargo build --release --bin shadecheck-wgpu
mkdir -p "$dist"
cp target/release-lto/shadecheck target/release/shadecheck-wgpu "$dist/"
ls -l "$dist/shadecheck" "$dist/shadecheck-wgpu"
