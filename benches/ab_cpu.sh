#!/bin/bash
# A/B CPU time of whole renders: each peer scene rendered by each binary in
# turn (alternating, so drifts in machine load hit all of them alike), one
# thread, user CPU seconds from /usr/bin/time; prints the median and all
# runs per scene and binary.
#
#   benches/ab_cpu.sh REPS SPP "SCENES" BIN_A BIN_B ...
#   benches/ab_cpu.sh 3 16 "fog smoke thick mesh" /tmp/old/voltrace target/release/voltrace
#
# SCENES are names of scenes/peer/peer-NAME.toml (run
# `python3 scenes/peer/make_assets.py` first). Output images go to a
# temporary folder and are removed.
set -euo pipefail
if [ $# -lt 4 ]; then
    sed -n 2,12p "$0"
    exit 2
fi
reps=$1 spp=$2 scenes=$3
shift 3
root=$(cd "$(dirname "$0")/.." && pwd)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for sc in $scenes; do
    for _ in $(seq "$reps"); do
        for b in "$@"; do
            /usr/bin/time -f "$sc $b %U" "$b" render "$root/scenes/peer/peer-$sc.toml" \
                --spp "$spp" --threads 1 --quiet --no-timings --out "$out/$sc.exr" 2>&1 | tail -1
        done
    done
done | python3 -c '
import collections, statistics, sys
runs = collections.defaultdict(list)
for line in sys.stdin:
    scene, binary, user = line.split()
    runs[(scene, binary)].append(float(user))
for (scene, binary), v in runs.items():
    print(f"{scene:6} {binary}: median {statistics.median(v):.2f} s user, runs {v}")
'
