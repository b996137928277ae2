#!/usr/bin/env bash
# Every side-by-side comparison with the tools a user would pick instead, in one run:
#   1. check and transpile --to spv vs glslangValidator (whole processes; scripts/bench-front.sh)
#   2. validating SPIR-V: `shadecheck check x.spv` (naga) vs `spirv-val` on the same module
#   3. FLIP: ours vs nv-flip (NVIDIA's C++) on a 512x512 pair (cargo bench --bench compare)
#   4. render: warm render + readback vs a bare wgpu draw; the f64 reference vs the render
#      (cargo bench --bench render)
# Criterion timings of every stage: cargo bench --bench pipeline. Results: BENCHMARKS.md.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export VK_ICD_FILENAMES=${VK_ICD_FILENAMES:-/usr/share/vulkan/icd.d/lvp_icd.x86_64.json}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
# The shipped build (target/dist), as bench-front.sh measures it.
scripts/build-release.sh
echo "== 1. front end vs glslangValidator"
scripts/bench-front.sh --no-build
echo "== 2. SPIR-V validation vs spirv-val"
python3 - <<'PY'
import statistics, subprocess, tempfile, time, pathlib
root = pathlib.Path.cwd()
out = pathlib.Path(tempfile.mkdtemp())
subprocess.run(["target/dist/shadecheck", "transpile", "shaders/glsl/phong", "--to", "spv", "-o", str(out)], check=True, stderr=subprocess.DEVNULL)
spv = str(out / "phong.frag.spv")
def t(cmd):
    s = time.perf_counter(); subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL); return time.perf_counter() - s
cmds = {"shadecheck check": ["target/dist/shadecheck", "check", spv], "spirv-val": ["spirv-val", "--target-env", "vulkan1.0", spv]}
times = {k: [] for k in cmds}
for _ in range(3):
    for c in cmds.values(): t(c)
for _ in range(31):
    for k, c in cmds.items(): times[k].append(t(c))
m = {k: statistics.median(v) * 1e3 for k, v in times.items()}
for k, v in m.items(): print(f"  {k:<18} {v:7.2f} ms (median of 31)")
print(f"  ratio shadecheck/spirv-val: {m['shadecheck check'] / m['spirv-val']:.2f}")
PY
echo "== 3. FLIP vs nv-flip"
cargo bench -q --bench compare 2>/dev/null
echo "== 4. render vs bare wgpu, reference vs render"
cargo bench -q --bench render 2>/dev/null
