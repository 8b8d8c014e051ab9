#!/usr/bin/env bash
# A single-node Slurm on 127.0.0.1 in a directory of its own (munge, slurmctld, slurmd),
# for tests and for trying the scripts without a cluster. Needs root (the daemons' user)
# and Debian's slurm-wlm and munge.
#   scripts/slurm/local_cluster.sh start DIR [CPUS]   # prints: export SLURM_CONF=DIR/slurm.conf
#   scripts/slurm/local_cluster.sh stop DIR
set -euo pipefail
cmd=${1:?start|stop}
dir=$(mkdir -p "${2:?directory}" && cd "$2" && pwd)
cpus=${3:-$(nproc)}
case "$cmd" in
start)
  for b in munged mungekey slurmctld slurmd sbatch sinfo; do
    command -v "$b" >/dev/null || { echo "local_cluster: $b not found (apt install slurm-wlm munge)" >&2; exit 3; }
  done
  mkdir -p "$dir/state" "$dir/spool" "$dir/munge"
  chmod 700 "$dir/munge"
  mungekey --create --keyfile="$dir/munge/munge.key" --force 2>/dev/null || \
    dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
  chmod 400 "$dir/munge/munge.key"
  munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" --seed-file="$dir/munge/munged.seed"
  # ports from the directory's name so that two clusters on one machine do not meet
  base=$((20000 + $(echo "$dir" | cksum | cut -d' ' -f1) % 20000))
  cat > "$dir/slurm.conf" <<CONF
ClusterName=modexlocal
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$base
SlurmdPort=$((base + 1))
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
MinJobAge=600
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=1000 State=UNKNOWN
PartitionName=local Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$dir/slurm.conf"
  slurmctld -f "$SLURM_CONF"
  slurmd -f "$SLURM_CONF" -N localhost
  for _ in $(seq 1 60); do
    if sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
      echo "export SLURM_CONF=$SLURM_CONF"
      exit 0
    fi
    sleep 0.5
  done
  echo "local_cluster: the node did not come up; logs in $dir" >&2
  sinfo >&2 || true
  tail -5 "$dir/slurmctld.log" "$dir/slurmd.log" >&2 || true
  exit 1
  ;;
stop)
  export SLURM_CONF="$dir/slurm.conf"
  for p in slurmd slurmctld munge/munged; do
    if [ -f "$dir/$p.pid" ]; then kill "$(cat "$dir/$p.pid")" 2>/dev/null || true; fi
  done
  # and whatever of this cluster outlived its pid file (every daemon names the directory)
  for _ in 1 2 3 4 5 6; do
    pgrep -f -- "$dir/" >/dev/null || break
    sleep 0.5
  done
  pkill -9 -f -- "$dir/" 2>/dev/null || true
  ;;
*)
  echo "usage: $0 start|stop DIR [CPUS]" >&2
  exit 2
  ;;
esac
