#!/usr/bin/env bash
# The main job on the shipped example: check the lecture's Gouraud demo and the per-fragment
# Phong reference shader, render Phong on the lecture's sphere and compare it with the exact
# f64 reference. Installs what is missing first (scripts/setup.sh). Output goes to demo-out/.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo build -q
sc=target/debug/shadecheck
mkdir -p demo-out
set -x
$sc check shaders/glsl/gouraud_demo shaders/glsl/phong
$sc reflect shaders/glsl/phong
$sc render shaders/glsl/phong -o demo-out/phong.png --against phong
$sc reference --model phong -o demo-out/reference.png
# A textured program (the next homework's diffuse map) on its scene's image, against the f64
# reference sampling the same texture.
$sc render fixtures/roles/textured_course --scene fixtures/roles/textured_course/scene.toml \
  -o demo-out/textured.png --against phong
$sc compare demo-out/reference.png demo-out/phong.png --diff demo-out/difference.png
# Grade the shipped example class (one correct submission, broken ones, an endless loop): exit 1
# means "some submissions fail", which is what this class is for.
$sc grade fixtures/class/submissions --reference fixtures/class/reference \
  --out demo-out/grade --force --report demo-out/grade/report.html || [ $? -eq 1 ]
