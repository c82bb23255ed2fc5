#!/usr/bin/env bash
# One stage of a study spread over a Slurm job array: every task runs
# `voltrace study STUDY.toml --out OUT --shard auto [FLAGS...]`.
#
#   sbatch --array=0-7 study-array.sbatch STUDY.toml OUT --reference   # the reference's parts
#   sbatch --array=0-31 study-array.sbatch STUDY.toml OUT              # the renders' rows
#
# Tasks write into one output folder, each only its own files
# (OUT/shards/rows-I-of-N.json, OUT/cache/...). A task whose rows are all
# there already does nothing, so a failed task I is re-run alone, with the
# same arguments: `SHARDS=N sbatch --array=I study-array.sbatch ...` (`--shard I/N`; a
# bare `--array=I` would be a 1-task array that does every render).
# submit-study.sh chains the whole study.
#SBATCH --job-name=voltrace-study
#SBATCH --array=0-7
#SBATCH --cpus-per-task=1
#SBATCH --output=voltrace-study-%A_%a.log
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: sbatch study-array.sbatch STUDY.toml OUT [FLAGS...]" >&2; exit 2; }
study=$1 out=$2; shift 2
shard=auto
[ -z "${SHARDS:-}" ] || shard=$SLURM_ARRAY_TASK_ID/$SHARDS
exec "${VOLTRACE:-voltrace}" study "$study" --out "$out" --shard "$shard" --quiet \
  --threads "${SLURM_CPUS_PER_TASK:-1}" "$@"
