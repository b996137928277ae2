#!/usr/bin/env bash
# CPU time of `grade --jobs 1` per submission, for one or more shadecheck binaries side by side.
#
#   scripts/grade-cpu.sh [-n SUBMISSIONS] [-r RUNS] BIN [BIN...]
#
# A class of SUBMISSIONS (50) copies of the example class's submissions that finish
# (fixtures/class/submissions without endless_loop) is graded with the default scenes at
# 512 x 512 by each binary in turn, RUNS (3) rounds, alternating, so a slow spell of a shared
# machine falls on every binary alike. Prints, per run, user + system seconds of the whole
# process tree (the batch, its children and their threads; the reference renders included)
# divided by the number of submissions, and the wall time. To compare with an older commit:
#   git worktree add --detach /tmp/old REV && (cd /tmp/old && cargo build --release)
#   scripts/grade-cpu.sh /tmp/old/target/release/shadecheck target/release/shadecheck
set -euo pipefail
n=50 runs=3
while getopts "n:r:" o; do
  case $o in n) n=$OPTARG ;; r) runs=$OPTARG ;; *) exit 2 ;; esac
done
shift $((OPTIND - 1))
[ $# -ge 1 ] || { echo "usage: $0 [-n N] [-r RUNS] BIN [BIN...]" >&2; exit 2; }
root=$(cd "$(dirname "$0")/.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
kinds=()
for d in "$root"/fixtures/class/submissions/*/; do
  k=$(basename "$d")
  [ "$k" = endless_loop ] || kinds+=("$k")
done
mkdir -p "$tmp/class"
for ((i = 0; i < n; i++)); do
  k=${kinds[$((i % ${#kinds[@]}))]}
  cp -r "$root/fixtures/class/submissions/$k" "$tmp/class/$(printf 's%03d' "$i")_$k"
done
for ((r = 1; r <= runs; r++)); do
  for bin in "$@"; do
    rm -rf "$tmp/out"
    /usr/bin/time -f "%U %S %e" -o "$tmp/time" "$bin" grade "$tmp/class" \
      --reference "$root/fixtures/class/reference" --out "$tmp/out" --jobs 1 --format json \
      >/dev/null 2>&1 || [ $? -eq 1 ]
    read -r u s e < <(tail -1 "$tmp/time")
    awk -v b="$bin" -v u="$u" -v s="$s" -v e="$e" -v n="$n" -v r="$r" \
      'BEGIN { printf "run %d  %-50s CPU per submission %.3f s  wall %.1f s\n", r, b, (u + s) / n, e }'
  done
done
