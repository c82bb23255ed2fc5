#!/usr/bin/env bash
# Submits a render as an N-task job array plus the merge as a dependent job;
# prints the two job ids.
#
#   submit-render.sh N PARTS OUT.exr [SCENE] [RENDER FLAGS...]
#   e.g. submit-render.sh 64 parts/ smoke.exr scenes/smoke.toml --spp 65536
#
# Extra sbatch options (partition, time, account) go in $SBATCH_ARGS.
set -euo pipefail
# Resolved through symlinks: the .sbatch files are beside the real script.
here=$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd -P)
[ $# -ge 3 ] || { echo "usage: $0 N PARTS OUT.exr [SCENE] [RENDER FLAGS...]" >&2; exit 2; }
n=$1 parts=$2 out=$3; shift 3
# shellcheck disable=SC2086
array=$(sbatch --parsable ${SBATCH_ARGS:-} --array=0-$((n - 1)) \
  "$here/render-array.sbatch" "$parts" "$@")
array=${array%%;*}
# shellcheck disable=SC2086
merge=$(sbatch --parsable ${SBATCH_ARGS:-} --dependency=afterok:"$array" \
  "$here/merge.sbatch" "$parts" "$out")
echo "render array $array, merge ${merge%%;*}"
