#!/usr/bin/env bash
# One single-task step of a sharded study:
#
#   sbatch --dependency=afterok:$ref study-step.sbatch STUDY.toml OUT --reference --merge
#   sbatch --dependency=afterok:$rows study-step.sbatch STUDY.toml OUT --collect
#
# `--reference --merge` merges the reference's parts into
# OUT/cache/reference.exr (and measures a time ladder's pilots once, for
# every task); `--collect` writes results.csv, results.json, the figures and
# report.md from every task's rows, and fails naming the renders (and
# tasks) still missing.
#SBATCH --job-name=voltrace-study-step
#SBATCH --cpus-per-task=1
#SBATCH --output=voltrace-study-step-%j.log
set -euo pipefail
[ $# -ge 3 ] || { echo "usage: sbatch study-step.sbatch STUDY.toml OUT FLAGS..." >&2; exit 2; }
study=$1 out=$2; shift 2
exec "${VOLTRACE:-voltrace}" study "$study" --out "$out" --quiet \
  --threads "${SLURM_CPUS_PER_TASK:-1}" "$@"
