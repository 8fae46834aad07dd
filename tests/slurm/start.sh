#!/usr/bin/env bash
# Start a single-node Slurm cluster with all its state in DIR (no systemd, no cgroups):
#   tests/slurm/start.sh DIR        then   export SLURM_CONF=DIR/slurm.conf
# Ports: SLURM_CTLD_PORT (default 6817) and SLURM_D_PORT (default 6818); one cluster
# per pair of ports. Stop it with tests/slurm/stop.sh DIR (only the daemons started here,
# by the PIDs in DIR). Needs root and Debian's slurm-wlm and munge.
set -euo pipefail
dir=${1:?usage: start.sh DIR}
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
ctld_port=${SLURM_CTLD_PORT:-6817}
d_port=${SLURM_D_PORT:-6818}
for bin in munged slurmctld slurmd sinfo sbatch; do
    command -v "$bin" >/dev/null || { echo "start.sh: $bin not found (apt-get install slurm-wlm munge)" >&2; exit 2; }
done
mkdir -p "$dir/state" "$dir/spool" "$dir/munge"
chmod 711 "$dir/munge"
key=$dir/munge/munge.key
[ -f "$key" ] || { head -c 1024 /dev/urandom > "$key"; chmod 400 "$key"; }
sock=$dir/munge/munge.socket
cpus=2
cat > "$dir/slurm.conf" <<CONF
ClusterName=curriculum-test
SlurmctldHost=localhost
SlurmctldPort=$ctld_port
SlurmdPort=$d_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$sock
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/jobcomp.txt
SchedulerParameters=batch_sched_delay=0
DependencyParameters=kill_invalid_depend
SlurmdParameters=config_overrides
ReturnToService=2
KillWait=5
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$dir/slurm.conf
munged -F --force --key-file="$key" --socket="$sock" --pid-file="$dir/munge/munged.pid" \
    --log-file="$dir/munge/munged.log" --seed-file="$dir/munge/munge.seed" > "$dir/munge/munged.out" 2>&1 &
echo $! > "$dir/munged.pid"
for _ in $(seq 100); do [ -S "$sock" ] && break; sleep 0.05; done
[ -S "$sock" ] || { echo "start.sh: munged did not start; see $dir/munge/munged.log" >&2; exit 1; }
slurmctld -D -i -f "$dir/slurm.conf" > "$dir/slurmctld.out" 2>&1 &
echo $! > "$dir/slurmctld.bgpid"
slurmd -D -N localhost -f "$dir/slurm.conf" > "$dir/slurmd.out" 2>&1 &
echo $! > "$dir/slurmd.bgpid"
for _ in $(seq 300); do
    state=$(sinfo -h -o %t 2>/dev/null || true)
    [ "$state" = idle ] && { echo "slurm up in $dir (SLURM_CONF=$dir/slurm.conf)"; exit 0; }
    sleep 0.1
done
echo "start.sh: the node did not become idle within 30 s (state: ${state:-none}); see $dir/slurmctld.log and $dir/slurmd.log" >&2
exit 1
