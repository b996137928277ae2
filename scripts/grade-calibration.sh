#!/usr/bin/env bash
# The measurements behind `grade`'s default thresholds (`Thresholds::default` in
# src/grade/mod.rs): mean and p99 FLIP over the object, per scene of the default set, for
#   - submissions that are correct but written differently (fixtures/grade-calibration/),
#   - the reference itself drawn on a finer sphere (64 x 32 instead of the lecture's 32 x 32),
#   - submissions with small mistakes made on purpose (Ns 20 % low, 10 % less diffuse, 1/d,
#     Blinn-Phong, Gouraud, no ambient),
# all against fixtures/class/reference. Prints the worst scene of each and how many scenes the
# default thresholds fail. Needs jq.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
bin=target/release/shadecheck
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

"$bin" grade fixtures/grade-calibration/submissions --reference fixtures/class/reference \
  --out "$tmp/a" --format json >"$tmp/a.json" 2>/dev/null || true

# The reference on a finer sphere, against the images of the lecture's sphere.
mkdir -p "$tmp/scenes" "$tmp/finer/reference_on_64x32_sphere"
cp fixtures/class/reference/* "$tmp/finer/reference_on_64x32_sphere/"
for f in fixtures/grade-scenes/*.toml; do
  out="$tmp/scenes/$(basename "$f")"
  if grep -q '^\[object\]' "$f"; then
    sed '/^\[object\]/a slices = 64\nstacks = 32' "$f" >"$out"
  else
    { cat "$f"; printf '\n[object]\nslices = 64\nstacks = 32\n'; } >"$out"
  fi
done
"$bin" grade "$tmp/finer" --reference "$tmp/a/reference" --scenes "$tmp/scenes" \
  --out "$tmp/b" --format json >"$tmp/b.json" 2>/dev/null || true

printf '%-28s %-7s %-40s %-34s %s\n' submission status "worst mean FLIP (scene)" \
  "worst p99 FLIP (scene)" "scenes failed"
for f in "$tmp/a.json" "$tmp/b.json"; do
  jq -r '.submissions[] |
    (.scenes | max_by(.flip_mean)) as $m | (.scenes | max_by(.flip_p99)) as $p |
    [.name, .status, "\($m.flip_mean) (\($m.scene))", "\($p.flip_p99 * 10000 | round / 10000) (\($p.scene))",
     "\([.scenes[] | select(.passed | not)] | length)/\(.scenes | length)"] | @tsv' "$f" |
    while IFS=$'\t' read -r n s m p k; do
      printf '%-28s %-7s %-40s %-34s %s\n' "$n" "$s" "$m" "$p" "$k"
    done
done
