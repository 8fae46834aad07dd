#!/usr/bin/env bash
# Stop the cluster that tests/slurm/start.sh DIR started: only its own daemons, by PID.
set -uo pipefail
dir=${1:?usage: stop.sh DIR}
for f in slurmd.bgpid slurmctld.bgpid munged.pid; do
    [ -f "$dir/$f" ] || continue
    pid=$(cat "$dir/$f")
    kill "$pid" 2>/dev/null || continue
    for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.05; done
    kill -9 "$pid" 2>/dev/null || true
done
exit 0
