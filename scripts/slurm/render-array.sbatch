#!/usr/bin/env bash
# A render spread over a Slurm job array: task I of N renders its share of
# the sample range (`--shard auto` reads SLURM_ARRAY_TASK_ID and
# SLURM_ARRAY_TASK_COUNT) as the part file PARTS/part-I.npz.
#
#   jid=$(sbatch --parsable --array=0-7 render-array.sbatch PARTS [SCENE] [RENDER FLAGS...])
#   sbatch --dependency=afterok:$jid merge.sbatch PARTS OUT.exr
#
# (submit-render.sh does both.) The binary is $VOLTRACE (default: voltrace on
# the PATH). The --array given to sbatch wins over the line below.
#
# A part is reproducible bytes, so a failed task I is re-run alone, with the
# same arguments: `SHARDS=N sbatch --array=I render-array.sbatch ...`. (A bare
# `--array=I` would be a 1-task array, and `--shard auto` the whole range;
# SHARDS=N makes it `--shard I/N`, I = SLURM_ARRAY_TASK_ID.) See
# docs/CLUSTER.md.
#SBATCH --job-name=voltrace-render
#SBATCH --array=0-7
#SBATCH --cpus-per-task=1
#SBATCH --output=voltrace-render-%A_%a.log
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: sbatch render-array.sbatch PARTS [SCENE] [RENDER FLAGS...]" >&2; exit 2; }
parts=$1; shift
mkdir -p "$parts"
if [ -n "${SHARDS:-}" ]; then
  index=$SLURM_ARRAY_TASK_ID shard=$SLURM_ARRAY_TASK_ID/$SHARDS
else
  index=$(( (SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-0}) / ${SLURM_ARRAY_TASK_STEP:-1} ))
  shard=auto
fi
exec "${VOLTRACE:-voltrace}" render "$@" --shard "$shard" --progress none \
  --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$parts/part-$index.npz"
