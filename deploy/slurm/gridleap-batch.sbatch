#!/usr/bin/env bash
# One gridleap batch job across a Slurm array: task K of N renders frames i = K (mod N) into
# one shared output folder (the manifest is merged under a file lock). Resubmitting the same
# array resumes: finished, intact frames are skipped.
#
#   sbatch --array=0-7 deploy/slurm/gridleap-batch.sbatch job.json /shared/out
#
# The array must start at 0 and be contiguous; N is the array size.
#SBATCH --job-name=gridleap-batch
#SBATCH --cpus-per-task=8
#SBATCH --mem=8G
#SBATCH --time=04:00:00
#SBATCH --output=gridleap-batch-%A_%a.log
set -euo pipefail
job=${1:?usage: sbatch --array=0-(N-1) gridleap-batch.sbatch JOB.json OUTDIR}
out=${2:?usage: sbatch --array=0-(N-1) gridleap-batch.sbatch JOB.json OUTDIR}
bin=${GRIDLEAP_BIN:-gridleap}
k=${SLURM_ARRAY_TASK_ID:?not running as an array task (use sbatch --array=0-N)}
n=${SLURM_ARRAY_TASK_COUNT:?SLURM_ARRAY_TASK_COUNT unset (Slurm >= 18.08 sets it for arrays)}
if [ "${SLURM_ARRAY_TASK_MIN:-0}" != 0 ]; then
  echo "gridleap-batch.sbatch: the array must start at 0 (got ${SLURM_ARRAY_TASK_MIN})" >&2
  exit 2
fi
# Stdout is a log file, so progress comes as JSON lines.
exec "$bin" batch "$job" -o "$out" --shard "$k/$n" --resume
