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
# Every task runs with --resume auto: re-submitting the same array (or
# Slurm requeueing a task after a time limit, a preemption or a node
# failure) continues each task's interrupted or time-limited part from its
# saved state (PARTS/part-I.partial.npz, written on SIGTERM and every
# $VOLTRACE_CHECKPOINT_EVERY seconds, default 600), and a task whose part is
# finished ends at once ("nothing to do"). A part holding another render
# (other scene, flags or shard count) is an error, never replaced. A task
# whose part stops at a scene's time limit exits 75, so the afterok merge
# waits. To re-run one task I alone (the I of part-I.npz):
# `sbatch --export=ALL,SHARDS=N --array=I render-array.sbatch ...` (a bare
# `--array=I` would be a 1-task array, and `--shard auto` the whole range,
# which --resume auto then refuses). See docs/CLUSTER.md.
#SBATCH --job-name=voltrace-render
#SBATCH --array=0-7
#SBATCH --cpus-per-task=1
#SBATCH --output=voltrace-render-%A_%a.log
#SBATCH --open-mode=append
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
echo "voltrace-render: task ${SLURM_ARRAY_TASK_ID} (part $index), job ${SLURM_JOB_ID:-?}, $(date -u +%FT%TZ)"
exec "${VOLTRACE:-voltrace}" render "$@" --shard "$shard" --resume auto \
  --checkpoint-every "${VOLTRACE_CHECKPOINT_EVERY:-600}" --progress none \
  --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$parts/part-$index.npz"
