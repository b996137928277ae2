# Grade a class on GitHub Actions: K jobs each grade one shard (`grade --shard k/K`), each
# uploads its output folder as an artifact, then one job merges them into the class's report.
# Copy to .github/workflows/grade.yml in the repository that holds the submissions.
#
# The shard count K is written twice: in `matrix.shard` (1..K) and in `--shard .../K`.
# tests/sharding.rs runs the lines between `# >>> grade` / `# <<< grade` and `# >>> merge` /
# `# <<< merge` on the example class, split three ways, and checks the merge equals one run.
name: grade

on:
  workflow_dispatch:

env:
  SUBMISSIONS: submissions     # one subfolder per student
  REFERENCE: reference         # the reference program (or a folder of <scene>.png images)
  GRADE_OPTIONS: --timeout 10  # any other `shadecheck grade` options (--scenes, --config, ...)

jobs:
  grade:
    runs-on: ubuntu-22.04      # 2 cores (GitHub's standard Linux runner for public repositories: 4)
    strategy:
      fail-fast: false
      matrix:
        shard: [1, 2, 3]
    steps:
      - uses: actions/checkout@v4
      - name: "Install lavapipe (software Vulkan, runners have no GPU)"
        run: sudo apt-get update && sudo apt-get install -y --no-install-recommends mesa-vulkan-drivers libvulkan1
      - name: Install shadecheck
        # From its source in this repository (e.g. a git submodule at tools/shadecheck); or put
        # a prebuilt Linux binary on PATH instead.
        run: cargo install --locked --path tools/shadecheck
      - name: Grade shard ${{ matrix.shard }} of 3
        run: |
          # >>> grade
          shadecheck grade "$SUBMISSIONS" --reference "$REFERENCE" --shard ${{ matrix.shard }}/3 --out grade-out-${{ matrix.shard }} $GRADE_OPTIONS || [ $? -eq 1 ]
          # <<< grade
      - uses: actions/upload-artifact@v4
        with:
          name: grade-out-${{ matrix.shard }}
          path: grade-out-${{ matrix.shard }}

  merge:
    needs: grade
    runs-on: ubuntu-22.04
    steps:
      - uses: actions/checkout@v4
      - name: Install shadecheck
        run: cargo install --locked --path tools/shadecheck
      - uses: actions/download-artifact@v4
        with:
          pattern: grade-out-*
          path: shards          # each artifact in shards/<its name>/
      - name: Merge the shards
        run: |
          # >>> merge
          shadecheck merge shards/grade-out-* --format json --report report --gradescope gradescope.json >grades.json || [ $? -eq 1 ]
          # <<< merge
      - uses: actions/upload-artifact@v4
        with:
          name: grades
          path: |
            grades.json
            gradescope.json
            report
