#!/usr/bin/env python3
"""Compares what GL accepts with what `shadecheck check` accepts, file by file.

Oracle: `glslangValidator FILE` (OpenGL semantics: no `-V`), and `glslangValidator -l` for the
fixture programs (linked, both stages). Inputs:
  - every file of ../shared/corpus/glslang/ and ../shared/corpus/naga/ whose `#version` is 330..430
    with no profile or `core` (`compatibility` and `es` are out of scope);
  - every program folder fixtures/programs/*/ and shaders/glsl/*/ (the course's shaders), checked
    as linked programs (WGSL-only folders have no glslang verdict).

Prints a table (file, glslang verdict, shadecheck verdict, first shadecheck diagnostic, first
glslang error) and a summary: agreements and each kind of disagreement, by shadecheck's first
diagnostic code.

Usage: scripts/dialect-diff.sh [--corpus DIR] [--only-diff] [--width N]
The binary is $SHADECHECK, else target/debug/shadecheck (built with `cargo build` when missing).
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GLSL_EXT = {".vert", ".frag", ".comp", ".vs", ".fs"}
GLSLANG_EXT = {".vs": ".vert", ".fs": ".frag"}
VERSION_RE = re.compile(r"^[ \t]*#[ \t]*version[ \t]+(\d+)[ \t]*([A-Za-z]*)", re.M)


# Why shadecheck rejects what glslang accepts, by its first error ("code: message"). The first
# matching pattern names the category; docs/dialect.md explains each one.
CAUSES = [
    (r"^entry-point:", "no main(): GL compiles such a unit, a program needs one"),
    (r"^recursion:", "recursion: GL rejects it at link time, glslang -l too"),
    (r"same group and binding", "a uniform and a buffer block share a name (GL: an error; glslang does not report it per file)"),
    (r"^varying-mismatch:", "shadecheck's link check is stricter than glslang -l (by design)"),
    (r"^location:", "Vulkan-style GLSL without locations (by design)"),
    (r"combined image samplers", "naga: no combined image samplers (sampler2D)"),
    (r"the qualifier `", "naga: layout qualifier not implemented (component, num_views, depth_*)"),
    (r"is not a type or qualifier", "naga: qualifier not implemented (coherent)"),
    (r"prototype of .* is not seen", "naga: prototype with unnamed parameters"),
    (r"unknown variable `gl_", "naga: built-in variable missing (gl_FragColor, gl_Layer, gl_Max*)"),
    (r"Unknown function 'matrixCompMult'|^undeclared: Unknown function", "naga: built-in function missing"),
    (r"terminateInvocation|preprocessor: ErrorDirective", "naga: extension not implemented"),
    (r"matCx2", "naga: matCx2 in a struct or uniform block (std140)"),
    (r"not host-shareable", "naga: bool in a uniform block member or array"),
    (r"varying error", "naga: matrix varying"),
    (r"never writes its position", "naga: vertex shader must write gl_Position"),
    (r"Can't lookup field", "naga: swizzle of a scalar (GLSL 4.20)"),
    (r"found In$|found Uniform$", "naga parser: two parameter qualifiers, or storage on block members"),
    (r"^redeclared:", "naga: redeclaring an unsized array with a size"),
]


def cause(code, msg):
    line = f"{code}: {msg}"
    for pattern, label in CAUSES:
        if re.search(pattern, line):
            return label
    return f"[{code}] other"


def version_of(path):
    text = path.read_bytes().decode("utf-8", "replace")
    m = VERSION_RE.search(text)
    if not m:
        return None, None
    return int(m.group(1)), (m.group(2) or None)


def in_scope(path):
    number, profile = version_of(path)
    return number is not None and 330 <= number <= 430 and profile in (None, "core")


def glslang(files, link):
    """Runs glslangValidator (GL semantics) on copies named as it expects. Returns (ok, first error)."""
    with tempfile.TemporaryDirectory() as tmp:
        args = ["glslangValidator"]
        if link:
            args.append("-l")
        for f in files:
            dst = Path(tmp) / (f.stem + GLSLANG_EXT.get(f.suffix, f.suffix))
            shutil.copyfile(f, dst)
            args.append(str(dst))
        p = subprocess.run(args, capture_output=True, text=True, errors="replace")
    out = p.stdout + p.stderr
    first = next(
        (l.strip() for l in out.splitlines() if l.startswith("ERROR:")), ""
    )
    first = re.sub(r"^ERROR: (\d+:\d+: )?", "", first)
    return p.returncode == 0, first


def shadecheck(binary, target):
    p = subprocess.run(
        [binary, "check", "--format", "json", str(target)],
        capture_output=True,
        text=True,
        errors="replace",
    )
    try:
        diags = json.loads(p.stdout)["diagnostics"]
    except (ValueError, KeyError):
        return False, "no-json", (p.stdout + p.stderr).strip()[:200]
    errors = [d for d in diags if d.get("severity") == "error"]
    ok = not errors and p.returncode == 0
    first = (errors or diags or [None])[0]
    if first is None:
        return ok, "", ""
    return ok, first.get("code", ""), first.get("message", "").replace("\n", " ")


def verdict(ok):
    return {True: "accept", False: "reject", None: "n/a"}[ok]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", default=str(ROOT.parent / "shared" / "corpus"))
    ap.add_argument("--only-diff", action="store_true", help="table rows for disagreements only")
    ap.add_argument("--width", type=int, default=60, help="message column width")
    args = ap.parse_args()

    binary = os.environ.get("SHADECHECK") or str(ROOT / "target" / "debug" / "shadecheck")
    if not Path(binary).exists():
        subprocess.run(["cargo", "build"], cwd=ROOT, check=True)
    if shutil.which("glslangValidator") is None:
        sys.exit("glslangValidator is not on PATH")

    cases = []  # (label, glslang files, link?, shadecheck target)
    corpus = Path(args.corpus)
    for sub in ("glslang", "naga"):
        for f in sorted((corpus / sub).iterdir()):
            if f.suffix in GLSL_EXT and in_scope(f):
                cases.append((f"{sub}/{f.name}", [f], False, f))
    for folder in ("fixtures/programs", "shaders/glsl"):
        if not (ROOT / folder).is_dir():
            continue
        for d in sorted((ROOT / folder).iterdir()):
            if not d.is_dir():
                continue
            files = sorted(f for f in d.iterdir() if f.suffix in GLSL_EXT)
            cases.append((f"{folder}/{d.name}/", files, True, d))

    rows = []
    summary = Counter()
    for label, files, link, target in cases:
        g_ok, g_err = glslang(files, link) if files else (None, "")
        s_ok, code, msg = shadecheck(binary, target)
        if g_ok is None:
            kind = "no glslang verdict (not GLSL)"
        elif g_ok == s_ok:
            kind = f"agree: both {verdict(s_ok)}"
        elif g_ok:
            kind = f"GL accepts, shadecheck rejects: {cause(code, msg)}"
        else:
            kind = "shadecheck accepts, GL rejects"
        summary[kind] += 1
        rows.append((label, verdict(g_ok), verdict(s_ok), code, msg, g_err, g_ok != s_ok))

    w = args.width
    name_w = max(len(r[0]) for r in rows)
    print(f"{'file':<{name_w}}  {'glslang':<7}  {'ours':<7}  {'first shadecheck diagnostic':<{w}}  first glslang error")
    print("-" * (name_w + w + 45))
    for label, gv, sv, code, msg, gerr, differs in rows:
        if args.only_diff and not differs:
            continue
        diag = f"{code}: {msg}" if code else ""
        mark = "*" if differs and gv != "n/a" else " "
        print(f"{label:<{name_w}}  {gv:<7}  {sv:<7}{mark} {diag[:w]:<{w}}  {gerr[:w]}")
    print()
    print(f"summary ({len(rows)} inputs; * marks a disagreement)")
    for kind, n in sorted(summary.items(), key=lambda kv: (not kv[0].startswith("agree"), kv[0])):
        print(f"  {n:4}  {kind}")


if __name__ == "__main__":
    main()
