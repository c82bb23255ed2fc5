#!/usr/bin/env bash
# Makes sure a single-node Slurm can be started here (start-slurm.sh): when
# slurmctld, slurmd, the client tools or munge are missing, installs them
# from the distribution (Debian: about 45 s and 3.5 MB once per machine).
# Exits non-zero, saying why, when they are missing and cannot be installed
# (not root, no apt-get).
set -euo pipefail
say() { echo "install-slurm: $*" >&2; }
need="/usr/sbin/slurmctld /usr/sbin/slurmd /usr/bin/sbatch /usr/bin/squeue /usr/bin/scontrol
      /usr/bin/sinfo /usr/sbin/munged /usr/sbin/mungekey /usr/bin/munge /usr/bin/unmunge"
missing=
for b in $need; do [ -x "$b" ] || missing="$missing $b"; done
[ -z "$missing" ] && exit 0
say "missing:$missing"
[ "$(id -u)" -eq 0 ] || { say "not root: cannot install slurmctld slurmd slurm-client munge"; exit 1; }
command -v apt-get >/dev/null || { say "no apt-get: install slurmctld slurmd slurm-client munge by hand"; exit 1; }
t0=$(date +%s)
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq >&2
apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge >&2
for b in $need; do [ -x "$b" ] || { say "$b still missing after the install"; exit 1; }; done
say "installed in $(( $(date +%s) - t0 )) s"
