#!/usr/bin/env bash
# Starts a single-node Slurm cluster from Debian's packages (munge, slurmctld,
# slurmd via their init scripts): ProctrackType=proctrack/linuxproc,
# TaskPlugin=task/none (no cgroups needed), one node with this machine's CPUs
# and memory, one partition. Idempotent; used by .ci/slurm.sh.
set -euo pipefail
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
  $SUDO apt-get update -qq || true
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq slurm-wlm munge >/dev/null
fi
HOST=$(hostname -s)
CPUS=$(nproc)
MEM_MB=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 512 ))

# munge: a key, its directories, the daemon.
if [ ! -s /etc/munge/munge.key ]; then
  if command -v mungekey >/dev/null; then $SUDO mungekey --create --force; else
    $SUDO dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none; fi
fi
$SUDO chown munge:munge /etc/munge/munge.key && $SUDO chmod 400 /etc/munge/munge.key
$SUDO mkdir -p /run/munge /var/log/munge /var/lib/munge
$SUDO chown munge:munge /run/munge /var/log/munge /var/lib/munge
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
  $SUDO /etc/init.d/munge start || $SUDO /etc/init.d/munge restart
  for _ in $(seq 50); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.1; done
fi
munge -n | unmunge >/dev/null

# slurm.conf: one node, this machine.
$SUDO mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/slurm
$SUDO chown slurm:slurm /var/spool/slurmctld /var/log/slurm 2>/dev/null || true
$SUDO tee /etc/slurm/slurm.conf >/dev/null <<CONF
# Written by vbi's .ci/slurm-cluster.sh: a single-node test cluster.
ClusterName=vbi-ci
SlurmctldHost=$HOST
SlurmUser=slurm
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurm/slurmctld.pid
SlurmdPidFile=/run/slurm/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
JobRequeue=1
SlurmctldTimeout=30
SlurmdTimeout=60
InactiveLimit=0
MinJobAge=600
KillWait=10
Waittime=0
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
NodeName=$HOST CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
CONF

if ! scontrol ping 2>/dev/null | grep -q "is UP"; then
  $SUDO /etc/init.d/slurmctld start || $SUDO /etc/init.d/slurmctld restart
fi
for _ in $(seq 100); do scontrol ping 2>/dev/null | grep -q "is UP" && break; sleep 0.2; done
if ! pgrep -x slurmd >/dev/null; then
  $SUDO /etc/init.d/slurmd start || $SUDO /etc/init.d/slurmd restart
fi
for _ in $(seq 150); do
  state=$(sinfo -h -n "$HOST" -o %T 2>/dev/null || true)
  case "$state" in idle*|mix*|alloc*) break ;; down*|drain*) $SUDO scontrol update NodeName="$HOST" State=RESUME 2>/dev/null || true ;; esac
  sleep 0.2
done
sinfo
state=$(sinfo -h -n "$HOST" -o %T)
case "$state" in idle*|mix*|alloc*) echo "slurm: node $HOST ($CPUS CPUs) is $state" ;;
  *) echo "slurm: node $HOST is '$state'"; tail -n 20 /var/log/slurm/slurmd.log /var/log/slurm/slurmctld.log || true; exit 1 ;; esac
