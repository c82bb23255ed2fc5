#!/usr/bin/env bash
# Overhead of render passes and checkpoints against one single pass, on the
# default scene and the smoke scene, whole renders of the release binary,
# alternating the variants within each repetition; prints medians of wall
# and CPU (user + system) time and their ratios to the single pass.
#
# usage: [EXTRA="--resolution 160,120"] benches/pass_overhead.sh [REPS] [OLD_BINARY]
#   OLD_BINARY: optionally a voltrace built from the commit before passes
#   existed (one pass, f64 Welford pixels), run as one more variant.
#   EXTRA: flags added to every render (e.g. a smaller resolution on a busy
#   machine; the spp stays the scene's, so the pass schedule is the real one).
set -euo pipefail
cd "$(dirname "$0")/.."
REPS=${1:-5}
OLD=${2:-}
BIN=target/release/voltrace
OUT=target/bench-passes
rm -rf "$OUT" && mkdir -p "$OUT"
cargo build --release --quiet

run() { # name, then the command: appends "name wall cpu" to $OUT/times
  local name=$1; shift
  /usr/bin/time -f "%e %U %S" -o "$OUT/t" "$@" >/dev/null 2>&1
  read -r wall user sys < "$OUT/t"
  echo "$name $wall $(echo "$user + $sys" | bc)" >> "$OUT/times"
}

for scene in default smoke; do
  if [ $scene = default ]; then args=(); spp=64; else args=(scenes/smoke.toml); spp=32; fi
  # shellcheck disable=SC2206
  args+=(${EXTRA:-})
  : > "$OUT/times"
  variants=(single auto checkpoint-1s)
  [ -n "$OLD" ] && variants+=(old)
  for rep in $(seq "$REPS"); do
    # Rotate the order so that no variant always runs first.
    n=${#variants[@]}
    for k in $(seq 0 $((n - 1))); do
      v=${variants[$(((k + rep) % n))]}
      case $v in
        single) run $v $BIN render "${args[@]}" --samples-per-pass $spp -q --out $OUT/s.exr ;;
        auto) run $v $BIN render "${args[@]}" -q --out $OUT/a.exr ;;
        checkpoint-1s) run $v $BIN render "${args[@]}" -q --out $OUT/c.exr --checkpoint $OUT/c.npz --checkpoint-every 1 ;;
        old) run $v "$OLD" render "${args[@]}" -q --out $OUT/o.exr ;;
      esac
    done
  done
  echo "## $scene scene ($REPS repetitions, alternating)"
  python3 - "$OUT/times" <<'PY'
import sys, statistics as st
rows = [l.split() for l in open(sys.argv[1])]
names = list(dict.fromkeys(r[0] for r in rows))
wall = {n: st.median(float(r[1]) for r in rows if r[0] == n) for n in names}
cpu = {n: st.median(float(r[2]) for r in rows if r[0] == n) for n in names}
print("| variant | median wall s | median CPU s | wall / single | CPU / single |")
print("|---|---|---|---|---|")
for n in names:
    print(f"| {n} | {wall[n]:.2f} | {cpu[n]:.2f} | {wall[n] / wall['single']:.3f} | {cpu[n] / cpu['single']:.3f} |")
PY
done
