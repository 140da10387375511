#!/usr/bin/env bash
# A one-node Slurm cluster on this host, for the Slurm executor's tests:
#   one_node_cluster.sh run CMD...   starts the cluster, runs CMD with SLURM_CONF pointing at it,
#                                    stops every daemon it started whatever CMD did, exits CMD's status
#                                    (a cluster that cannot start is said loudly; CMD then runs without)
#   one_node_cluster.sh start | stop start or stop it by hand (state under $DAGE_SLURM_DIR)
# Needs root (munged and slurmd run as root here), slurm-wlm and munge (setup.sh installs them).
# Everything lives under one folder: its own munge key and socket, slurm.conf, spool, state and
# logs, so nothing in /etc is touched and a second cluster elsewhere is not disturbed.
# Completed jobs are written by jobcomp/filetxt to $DAGE_SLURM_DIR/jobcomp.txt (there is no
# slurmdbd, so no sacct): a job's start and end times are read from there.
# Batch jobs are scheduled as soon as one ends or is submitted (batch_sched_delay=0,
# sched_min_interval=0): the tests' units take a second or two, and Slurm's default deferral
# of up to 3 s would otherwise be most of their time.
set -uo pipefail
D=${DAGE_SLURM_DIR:-/tmp/dage-slurm}
HOST=$(hostname -s)

die() { echo "one_node_cluster: $*" >&2; exit 1; }

stop() {
  # Jobs first, so no job script outlives the cluster.
  if [ -f "$D/slurmctld.pid" ]; then
    SLURM_CONF="$D/slurm.conf" scancel --user="$(id -un)" 2>/dev/null || true
    for _ in $(seq 50); do
      [ -z "$(SLURM_CONF="$D/slurm.conf" squeue -h -o %i 2>/dev/null)" ] && break
      sleep 0.1
    done
  fi
  for f in slurmd slurmctld munged; do
    if [ -f "$D/$f.pid" ]; then
      kill "$(cat "$D/$f.pid")" 2>/dev/null || true
    fi
  done
  # Daemons that did not write a pid file yet (killed during start-up).
  pkill -f "slurmd -f $D/slurm.conf" 2>/dev/null || true
  pkill -f "slurmctld -f $D/slurm.conf" 2>/dev/null || true
  pkill -f "munged --socket=$D/munge.socket" 2>/dev/null || true
  for _ in $(seq 50); do
    pgrep -f "$D/slurm.conf|$D/munge.socket" >/dev/null || break
    sleep 0.1
  done
  pkill -f "$D/spool/" 2>/dev/null || true
  rm -f "$D"/*.pid
}

start() {
  [ "$(id -u)" -eq 0 ] || die "needs root (munged and slurmd run as root); run it with sudo"
  for b in munged mungekey slurmctld slurmd sinfo sbatch; do
    command -v "$b" >/dev/null || PATH=$PATH:/usr/sbin command -v "$b" >/dev/null ||
      die "$b not found; ./setup.sh installs slurm-wlm and munge"
  done
  export PATH=$PATH:/usr/sbin
  stop
  mkdir -p "$D/state" "$D/spool" "$D/munge"
  chmod 700 "$D/munge"
  [ -f "$D/munge/munge.key" ] || mungekey --create --keyfile="$D/munge/munge.key" --force >/dev/null ||
    die "mungekey failed"
  chmod 400 "$D/munge/munge.key"
  munged --socket="$D/munge.socket" --key-file="$D/munge/munge.key" --pid-file="$D/munged.pid" \
    --log-file="$D/munged.log" --seed-file="$D/munge/munge.seed" --force ||
    die "munged did not start; see $D/munged.log"
  local node
  node=$(slurmd -C | head -1) || die "slurmd -C failed"
  cat > "$D/slurm.conf" <<EOF
ClusterName=dage-one-node
SlurmctldHost=$HOST
AuthType=auth/munge
AuthInfo=socket=$D/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0,sched_min_interval=0
MpiDefault=none
ReturnToService=2
StateSaveLocation=$D/state
SlurmdSpoolDir=$D/spool
SlurmctldPidFile=$D/slurmctld.pid
SlurmdPidFile=$D/slurmd.pid
SlurmctldLogFile=$D/slurmctld.log
SlurmdLogFile=$D/slurmd.log
SlurmctldPort=${DAGE_SLURMCTLD_PORT:-16817}
SlurmdPort=${DAGE_SLURMD_PORT:-16818}
JobCompType=jobcomp/filetxt
JobCompLoc=$D/jobcomp.txt
MinJobAge=600
SlurmctldTimeout=30
SlurmdTimeout=30
$node
PartitionName=main Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
  export SLURM_CONF="$D/slurm.conf"
  slurmctld -f "$D/slurm.conf" -c -i || die "slurmctld did not start; see $D/slurmctld.log"
  slurmd -f "$D/slurm.conf" || die "slurmd did not start; see $D/slurmd.log"
  for _ in $(seq 60); do
    state=$(sinfo -h -N -o '%T' 2>/dev/null | head -1)
    case "$state" in idle*) echo "one_node_cluster: node $HOST idle ($D/slurm.conf)"; return 0 ;; esac
    sleep 0.5
  done
  die "node never became idle (state '${state:-none}'); see $D/slurmctld.log and $D/slurmd.log"
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  run)
    shift
    [ $# -gt 0 ] || die "usage: one_node_cluster.sh run CMD..."
    trap stop EXIT
    # In a subshell: a start that fails stops there, and CMD still runs (its tests then skip).
    if (start); then
      export SLURM_CONF="$D/slurm.conf" PATH=$PATH:/usr/sbin
    else
      echo "one_node_cluster: *** the cluster did not start; running '$*' without it ***" >&2
      unset SLURM_CONF
    fi
    "$@"
    exit $?
    ;;
  *) die "usage: one_node_cluster.sh start|stop|run CMD..." ;;
esac
