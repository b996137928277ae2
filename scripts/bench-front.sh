#!/usr/bin/env python3
"""Times shadecheck's front end against glslangValidator, as whole processes, side by side.

On the course program fixtures/programs/gouraud_demo (copied to .vert/.frag for glslang):
  (a) check:     `shadecheck check a.vs a.fs`               vs `glslangValidator -l a.vert a.frag`
  (b) SPIR-V:    `shadecheck transpile DIR --to spv -o OUT` vs `glslangValidator -V -R --aml --amb
                 -o out.spv a.vert` (and the same for a.frag: one process per stage, as glslang
                 takes one output per run; the two per-stage medians are summed)
Each command runs --runs times (default 31, at least 30), in blocks: a round runs each command of
a comparison BLOCK times in a row (the first run of a block is a warm-up, not counted), then the
next command, and rounds repeat until every command has its runs, so drift in machine load hits
both sides alike (as run-by-run alternation does) while each counted run follows a run of the
same command, as a command run again and again does (and as hyperfine times one). Alternating
run by run instead charges the first run after glslang's 45 ms process with the caches and page
lists it leaves behind: `check` measured 2.07 ms there against 1.55 and 1.46 ms for the next two
runs of the same binary in one round, while glslang's own time does not move. Prints each median
(and the spread: min and 90th percentile) in milliseconds, and the ratio shadecheck/glslang.

Times target/dist/shadecheck, built first by scripts/build-release.sh (skip with --no-build):
`check` and `transpile` run in it, whole-program LTO and, on x86-64 GNU/Linux, linked
statically. With --dynamic, it also times the same build linked dynamically (the same profile,
copied aside before the static link), side by side. Usage:
  scripts/bench-front.sh [--runs N] [--no-build] [--dynamic] [--program DIR]
"""

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GLSLANG_EXT = {".vs": ".vert", ".fs": ".frag"}


def run_once(cmd):
    start = time.perf_counter()
    p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    elapsed = time.perf_counter() - start
    if p.returncode != 0:
        sys.exit(f"failed (exit {p.returncode}): {' '.join(map(str, cmd))}")
    return elapsed


BLOCK = 5


def bench(commands, runs):
    """Runs each named command `runs` times (counted), in blocks. Returns {name: [seconds]}."""
    times = {name: [] for name in commands}
    while any(len(t) < runs for t in times.values()):
        for name, cmd in commands.items():
            run_once(cmd)  # the block's warm-up
            for _ in range(min(BLOCK - 1, runs - len(times[name]))):
                times[name].append(run_once(cmd))
    return times


def ms(x):
    return f"{x * 1000:8.2f}"


def describe(name, t):
    t = sorted(t)
    p90 = t[min(len(t) - 1, int(0.9 * len(t)))]
    med = statistics.median(t)
    print(f"  {name:<44} median {ms(med)} ms   (min {ms(t[0])}, p90 {ms(p90)})")
    return med


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=31)
    ap.add_argument("--no-build", action="store_true")
    ap.add_argument("--dynamic", action="store_true")
    ap.add_argument("--program", default=str(ROOT / "fixtures" / "programs" / "gouraud_demo"))
    args = ap.parse_args()
    if args.runs < 30:
        sys.exit("--runs must be at least 30")
    shadecheck = ROOT / "target" / "dist" / "shadecheck"
    dynamic = None
    if args.dynamic:
        subprocess.run(["cargo", "build", "--profile", "release-lto", "--bin", "shadecheck"],
                       cwd=ROOT, check=True)
        dynamic = Path(tempfile.mkdtemp()) / "shadecheck-dynamic"
        shutil.copyfile(ROOT / "target" / "release-lto" / "shadecheck", dynamic)
        dynamic.chmod(0o755)
    if not args.no_build:
        subprocess.run([ROOT / "scripts" / "build-release.sh"], cwd=ROOT, check=True)
    glslang = shutil.which("glslangValidator") or sys.exit("glslangValidator is not on PATH")

    program = Path(args.program)
    sources = sorted(f for f in program.iterdir() if f.suffix in GLSLANG_EXT)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        copies = []
        for f in sources:
            dst = tmp / ("a" + GLSLANG_EXT[f.suffix])
            shutil.copyfile(f, dst)
            copies.append(dst)
        print(f"program: {program} ({', '.join(f.name for f in sources)}); {args.runs} runs each")
        print(f"{subprocess.run([glslang, '--version'], capture_output=True, text=True).stdout.splitlines()[0]}")
        linking = subprocess.run(["file", "-b", shadecheck], capture_output=True, text=True).stdout
        print(f"shadecheck: {'statically' if 'statically linked' in linking else 'dynamically'} linked")

        print("\n(a) parse + validate + link check")
        cmds = {
            "shadecheck check a.vs a.fs": [shadecheck, "check", *sources],
            "glslangValidator -l a.vert a.frag": [glslang, "-l", *copies],
        }
        if dynamic:
            cmds["the same check, linked dynamically"] = [dynamic, "check", *sources]
        a = bench(cmds, args.runs)
        meds = {name: describe(name, t) for name, t in a.items()}
        ours_a = meds["shadecheck check a.vs a.fs"]
        theirs_a = meds["glslangValidator -l a.vert a.frag"]
        print(f"  ratio shadecheck / glslang: {ours_a / theirs_a:.3f} (glslang / shadecheck: {theirs_a / ours_a:.1f}x)")
        if dynamic:
            print(f"  ratio static / dynamic: {ours_a / meds['the same check, linked dynamically']:.2f}")

        print("\n(b) GLSL to SPIR-V, both stages")
        cmds = {"shadecheck transpile DIR --to spv -o OUT": [
            shadecheck, "transpile", program, "--to", "spv", "-o", tmp / "out"]}
        for c in copies:
            cmds[f"glslangValidator -V -R --aml --amb {c.name}"] = [
                glslang, "-V", "-R", "--aml", "--amb", "-o", tmp / f"{c.name}.spv", c]
        b = bench(cmds, args.runs)
        meds = {name: describe(name, t) for name, t in b.items()}
        ours_b = meds.pop("shadecheck transpile DIR --to spv -o OUT")
        theirs_b = sum(meds.values())
        print(f"  {'glslangValidator, both stages (sum of medians)':<44} median {ms(theirs_b)} ms")
        print(f"  ratio shadecheck / glslang: {ours_b / theirs_b:.3f} (glslang / shadecheck: {theirs_b / ours_b:.1f}x)")


if __name__ == "__main__":
    main()
