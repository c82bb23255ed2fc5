#!/usr/bin/env bash
# The Slurm test (run by tests/cluster_slurm.rs): starts a single-node Slurm
# in a fresh temp folder, then with the shipped scripts in scripts/slurm/
#
#   1. a render as an 8-task job array (--shard auto) plus a dependent merge
#      job (--dependency=afterok): the merged EXR must equal the same render
#      done in one process byte for byte; task 3 re-run alone must write the
#      same part bytes;
#   1b. an interrupted task (SIGTERM through scancel -b, after a periodic
#      state write), then the same array re-submitted: the interrupted task
#      continues its part-0.partial.npz, the finished one does nothing, and
#      the merge equals the one-process render byte for byte;
#   2. tests/cluster/study.toml as the chain reference parts (8 tasks) ->
#      reference merge -> rows (8 tasks) -> collect, next to the same study
#      run in one process (the Rust test compares the two).
#
#   slurm-test.sh VOLTRACE_BINARY WORK_DIR
#
# Writes WORK/render/{single,merged}.exr, WORK/study/{single,sharded}/...;
# stops the cluster on exit, and on failure prints the jobs' logs and the
# daemons' log tails. Prints the time of each step.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)
scripts=$(cd "$here/../../scripts/slurm" && pwd -P)
[ $# -eq 2 ] || { echo "usage: $0 VOLTRACE_BINARY WORK_DIR" >&2; exit 2; }
export VOLTRACE=$1
work=$2
rm -rf "$work"; mkdir -p "$work"
work=$(cd "$work" && pwd -P)
now() { date +%s.%N; }
t_all=$(now)
dt() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }
say() { echo "slurm-test: $*" >&2; }

# The cluster's own folder: short (unix socket paths), outside the work dir.
cdir=$(mktemp -d "${TMPDIR:-/tmp}/vt-slurm.XXXXXX")
logs() {
  for f in "$work"/*/*.log "$cdir"/c/log/slurmctld.log "$cdir"/c/log/slurmd-n1.log; do
    [ -s "$f" ] || continue
    echo "----- tail of $f" >&2; tail -n 20 "$f" >&2
  done
}
finish() {
  rc=$?
  [ "$rc" -eq 0 ] || { say "FAILED (exit $rc)"; logs; }
  "$here/stop-slurm.sh" "$cdir/c" >/dev/null 2>&1 || say "stop-slurm.sh failed"
  rm -rf "$cdir"
  exit "$rc"
}
trap finish EXIT
fail() { say "ERROR: $*"; exit 1; }

t=$(now)
# 8 job slots on the one node, so that an 8-task array runs at once (the
# real cores are shared either way).
slurm_env=$(SLURM_NODE_CPUS=8 "$here/start-slurm.sh" "$cdir/c")
eval "$slurm_env"
say "cluster up in $(dt "$t") s"

# Waits until the jobs $@ have left the queue (at most 180 s); fails at once
# if one of them waits on a dependency that can never be satisfied.
wait_jobs() {
  local ids; ids=$(IFS=,; echo "$*")
  for _ in $(seq 1 1800); do
    local q; q=$(squeue -h -j "$ids" -o '%i %T %r' 2>/dev/null || true)
    [ -z "$q" ] && return 0
    case $q in *DependencyNeverSatisfied*) fail "a job's dependency failed: $q";; esac
    sleep 0.1
  done
  fail "jobs $ids still queued after 180 s: $(squeue -h -j "$ids" -o '%i %T %r' | tr '\n' ' ')"
}
# Every task of each job $@ ended COMPLETED (exit 0).
check_completed() {
  local j states
  for j in "$@"; do
    states=$(scontrol -o show job "$j" | grep -o 'JobState=[A-Z_]*' | sort -u | tr '\n' ' ')
    [ "$states" = "JobState=COMPLETED " ] || fail "job $j: $states"
  done
}
ids() { grep -o '[0-9][0-9]*' <<<"$1" | tr '\n' ' '; }

# 1. The render.
mkdir -p "$work/render"; cd "$work/render"
render_flags=(--resolution 40,28 --spp 16 --no-timings)
t=$(now)
"$VOLTRACE" render "${render_flags[@]}" -q --out single.exr
say "single render in $(dt "$t") s"
t=$(now)
# shellcheck disable=SC2207
jobs=($(ids "$("$scripts/submit-render.sh" 8 parts merged.exr "${render_flags[@]}")"))
wait_jobs "${jobs[@]}"
check_completed "${jobs[@]}"
[ "$(ls parts/part-*.npz | wc -l)" -eq 8 ] || fail "not 8 parts: $(ls parts)"
cmp single.exr merged.exr || fail "the merged render differs from the single render"
say "render array (8 tasks) + merge in $(dt "$t") s: merged.exr = single.exr byte for byte"
# A failed task is re-run alone: the same part bytes.
t=$(now)
cp parts/part-3.npz part-3.first.npz
rm parts/part-3.npz
jid=$(SHARDS=8 sbatch --parsable --array=3 "$scripts/render-array.sbatch" parts "${render_flags[@]}")
wait_jobs "${jid%%;*}"
check_completed "${jid%%;*}"
cmp part-3.first.npz parts/part-3.npz || fail "the re-run task 3 wrote other bytes"
[ "$(ls parts/part-*.npz | wc -l)" -eq 8 ] || fail "the re-run wrote another part: $(ls parts)"
say "task 3 re-run alone in $(dt "$t") s: the same part bytes"

# 1b. Interrupted, re-submitted, continued (hostile round 10: a re-run
# started from sample 0 and threw the saved state away).
mkdir -p "$work/resume"; cd "$work/resume"
long_flags=(--resolution 40,28 --spp 2048 --no-timings)
t=$(now)
"$VOLTRACE" render "${long_flags[@]}" -q --threads 2 --out single.exr
say "single longer render in $(dt "$t") s"
t=$(now)
jid=$(VOLTRACE_CHECKPOINT_EVERY=0.3 sbatch --parsable --array=0-1 \
  "$scripts/render-array.sbatch" parts "${long_flags[@]}")
jid=${jid%%;*}
for _ in $(seq 1 1200); do [ -f parts/part-0.partial.npz ] && break; sleep 0.05; done
[ -f parts/part-0.partial.npz ] || fail "task 0 wrote no periodic state"
scancel -b --signal=TERM "${jid}_0"
wait_jobs "$jid"
[ ! -f parts/part-0.npz ] || fail "task 0 finished before the signal: make the render longer"
[ -f parts/part-0.partial.npz ] || fail "the interrupted task 0 left no part-0.partial.npz"
jid2=$(VOLTRACE_CHECKPOINT_EVERY=0.3 sbatch --parsable --array=0-1 \
  "$scripts/render-array.sbatch" parts "${long_flags[@]}")
jid2=${jid2%%;*}
wait_jobs "$jid2"
check_completed "$jid2"
grep -q "continuing parts/part-0.partial.npz" "voltrace-render-${jid2}_0.log" \
  || fail "the re-submitted task 0 did not continue its state: $(cat "voltrace-render-${jid2}_0.log")"
grep -q "nothing to do" "voltrace-render-${jid2}_1.log" \
  || fail "the re-submitted finished task 1 rendered again: $(cat "voltrace-render-${jid2}_1.log")"
[ ! -f parts/part-0.partial.npz ] || fail "the superseded part-0.partial.npz was left"
mjid=$(sbatch --parsable "$scripts/merge.sbatch" parts merged.exr)
wait_jobs "${mjid%%;*}"
check_completed "${mjid%%;*}"
cmp single.exr merged.exr || fail "the continued render differs from the single render"
say "interrupted task continued by re-submitting the array in $(dt "$t") s: merged.exr = single.exr"

# 2. The study.
mkdir -p "$work/study"; cd "$work/study"
cp "$here/study.toml" "$here/study-scene.toml" .
t=$(now)
"$VOLTRACE" study study.toml --out single --quiet --threads 2
say "single study in $(dt "$t") s"
t=$(now)
# shellcheck disable=SC2207
jobs=($(ids "$("$scripts/submit-study.sh" 8 8 study.toml sharded)"))
wait_jobs "${jobs[@]}"
check_completed "${jobs[@]}"
[ -s sharded/report.md ] || fail "no sharded/report.md"
[ "$(ls sharded/shards/rows-*-of-8.json | wc -l)" -ge 1 ] || fail "no rows files"
say "study chain (8 reference parts, merge, 8 row tasks, collect) in $(dt "$t") s"
say "all Slurm steps in $(dt "$t_all") s"
