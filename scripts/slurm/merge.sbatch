#!/usr/bin/env bash
# Merges the part files of a render job array (render-array.sbatch) into
# one image, bit for bit the render done on one machine. Submit it after the
# array with --dependency=afterok:JOBID, so that it runs only when every
# task succeeded:
#
#   sbatch --dependency=afterok:$jid merge.sbatch PARTS OUT.exr
#
# A part missing (a task failed) is an error naming the missing samples,
# an unfinished one (a time limit) an error naming the part.
#SBATCH --job-name=voltrace-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=voltrace-merge-%j.log
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: sbatch merge.sbatch PARTS OUT.exr" >&2; exit 2; }
# part-I.npz only: an interrupted attempt's part-I.partial.npz is state for
# --resume auto, not a part (left by a cancelled duplicate, it overlapped).
parts=()
shopt -s nullglob # no parts: an empty list, refused below, not the pattern
for f in "$1"/part-*.npz; do
  case $f in *.partial.npz) ;; *) parts+=("$f") ;; esac
done
[ ${#parts[@]} -gt 0 ] || { echo "merge.sbatch: no part-*.npz in $1" >&2; exit 1; }
exec "${VOLTRACE:-voltrace}" merge "${parts[@]}" --out "$2"
