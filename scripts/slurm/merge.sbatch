#!/usr/bin/env bash
# Merges the part files of a render job array (render-array.sbatch) into
# one image, bit for bit the render done on one machine. Submit it after the
# array with --dependency=afterok:JOBID, so that it runs only when every
# task succeeded:
#
#   sbatch --dependency=afterok:$jid merge.sbatch PARTS OUT.exr
#
# A part missing (a task failed) is an error naming the missing samples.
#SBATCH --job-name=voltrace-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=voltrace-merge-%j.log
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: sbatch merge.sbatch PARTS OUT.exr" >&2; exit 2; }
exec "${VOLTRACE:-voltrace}" merge "$1"/part-*.npz --out "$2"
