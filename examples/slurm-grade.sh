#!/usr/bin/env bash
# Grade a class on a Slurm cluster: an array of K tasks, each grading one shard
# (`grade --shard k/K`) into grade-out-k/, then one merge job.
#
#   jid=$(sbatch --parsable examples/slurm-grade.sh)
#   sbatch --dependency=afterok:$jid --wrap "bash examples/slurm-grade.sh merge"
#
# K is the array's size (--array=1-K below); every task must see the same working folder
# (a shared file system), where the grade-out-* folders, grades.json, gradescope.json and
# report/ land. Needs shadecheck on PATH and lavapipe (mesa-vulkan-drivers) or a GPU driver on
# the nodes. tests/sharding.rs runs this script as three array tasks and a merge on the example
# class and checks the merge equals one run.
#SBATCH --job-name=shadecheck-grade
#SBATCH --array=1-3
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=grade-%A_%a.log
set -euo pipefail

SUBMISSIONS="${SUBMISSIONS:-submissions}"  # one subfolder per student
REFERENCE="${REFERENCE:-reference}"        # the reference program (or <scene>.png images)
GRADE_OPTIONS="${GRADE_OPTIONS:---timeout 10}"

if [ "${1:-}" = merge ]; then
  # >>> merge
  shadecheck merge grade-out-* --format json --report report --gradescope gradescope.json >grades.json || [ $? -eq 1 ]
  # <<< merge
  exit 0
fi

k="${SLURM_ARRAY_TASK_ID:?run this as an array job (sbatch), or with the argument merge}"
shards="${SLURM_ARRAY_TASK_COUNT:?run this as an array job (sbatch)}"
# >>> grade
shadecheck grade "$SUBMISSIONS" --reference "$REFERENCE" --shard "$k/$shards" --out "grade-out-$k" --jobs "${SLURM_CPUS_PER_TASK:-2}" $GRADE_OPTIONS || [ $? -eq 1 ]
# <<< grade
