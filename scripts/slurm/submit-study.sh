#!/usr/bin/env bash
# Submits a whole study as a chain of four jobs, each waiting for the one
# before to succeed (--dependency=afterok):
#
#   1. an R-task array: the reference's parts   (study --reference --shard auto)
#   2. one task: the reference merged, pilots  (study --reference --merge)
#   3. an N-task array: the renders' rows       (study --shard auto)
#   4. one task: the report                     (study --collect)
#
#   submit-study.sh R N STUDY.toml OUT
#
# Prints the four job ids. A reference given as an EXR file or the raymarch
# integrator is cheap: R = 1 is fine. Extra sbatch options go in $SBATCH_ARGS.
set -euo pipefail
# Resolved through symlinks: the .sbatch files are beside the real script.
here=$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd -P)
[ $# -eq 4 ] || { echo "usage: $0 R N STUDY.toml OUT" >&2; exit 2; }
r=$1 n=$2 study=$3 out=$4
submit() { local id; id=$(sbatch --parsable ${SBATCH_ARGS:-} "$@"); echo "${id%%;*}"; }
# shellcheck disable=SC2086
ref=$(submit --array=0-$((r - 1)) "$here/study-array.sbatch" "$study" "$out" --reference)
merge=$(submit --dependency=afterok:"$ref" "$here/study-step.sbatch" "$study" "$out" --reference --merge)
rows=$(submit --dependency=afterok:"$merge" --array=0-$((n - 1)) "$here/study-array.sbatch" "$study" "$out")
collect=$(submit --dependency=afterok:"$rows" "$here/study-step.sbatch" "$study" "$out" --collect)
echo "reference parts $ref, reference merge $merge, rows $rows, collect $collect"
