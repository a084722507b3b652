#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for the duration of one command:
#
#   scripts/slurm/local_cluster.sh COMMAND [ARGS...]
#
# starts munged, slurmctld and slurmd on localhost from a slurm.conf generated in a temporary
# folder (the node: this machine's CPUs and memory as `slurmd -C` reports them; state, spool,
# pid and log files, the munge key and socket all in that folder), runs COMMAND with SLURM_CONF
# pointing there (so sbatch, squeue and scontrol talk to this cluster and no other), then stops
# the daemons and exits with COMMAND's status. Nothing outside the folder is read or written:
# no /etc/slurm, /etc/munge or systemd. Meant for containers without cgroups:
# proctrack/linuxproc, task/none, select/cons_tres by CPU.
#
# Needs Debian's `slurm-wlm` and `munge` (slurmctld, slurmd, sbatch, munged). Run as root (the
# daemons switch to no other user). PROPRIO_SLURM_KEEP=1 keeps the folder (its path is printed);
# the daemons' logs are printed when the cluster does not come up or COMMAND fails.
set -euo pipefail

if [ $# -eq 0 ]; then
    echo "usage: $0 COMMAND [ARGS...]" >&2
    exit 2
fi
for b in munged slurmctld slurmd sbatch sinfo scontrol; do
    if ! command -v "$b" >/dev/null 2>&1 && [ ! -x "/usr/sbin/$b" ]; then
        echo "$0: $b not found (apt-get install -y slurm-wlm munge)" >&2
        exit 127
    fi
done
export PATH="$PATH:/usr/sbin"

dir=$(mktemp -d "${TMPDIR:-/tmp}/proprio-slurm.XXXXXX")
# Others may traverse (munge's clients need its socket), not list or write.
chmod 711 "$dir"
pids=()

logs() {
    for f in "$dir"/*.log "$dir"/*.out; do
        [ -f "$f" ] || continue
        echo "---- $f (last 40 lines)" >&2
        tail -n 40 "$f" >&2
    done
}

stop() {
    local status=$?
    # Our own daemons only, by the ids we started them with; slurmd first (it holds jobs).
    for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
        kill "${pids[i]}" 2>/dev/null || true
    done
    for pid in "${pids[@]}"; do
        for _ in $(seq 50); do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.1
        done
        kill -9 "$pid" 2>/dev/null || true
    done
    if [ "$status" -ne 0 ]; then
        logs
    fi
    if [ "${PROPRIO_SLURM_KEEP:-0}" = 1 ]; then
        echo "$0: kept $dir" >&2
    else
        rm -rf "$dir"
    fi
    exit "$status"
}
trap stop EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# Two free TCP ports (the defaults 6817/6818 may belong to a real cluster on this machine).
free_port() {
    local p
    for _ in $(seq 200); do
        p=$((20000 + RANDOM % 20000))
        if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then
            echo "$p"
            return
        fi
    done
    echo "$0: no free port found" >&2
    return 1
}
ctld_port=$(free_port)
slurmd_port=$(free_port)
while [ "$slurmd_port" = "$ctld_port" ]; do slurmd_port=$(free_port); done

# munge: a fresh key and a socket in the folder; --force accepts /tmp's permissions.
head -c 1024 /dev/urandom >"$dir/munge.key"
chmod 400 "$dir/munge.key"
munged --foreground --force \
    --key-file="$dir/munge.key" --socket="$dir/munge.socket" \
    --pid-file="$dir/munged.pid" --log-file="$dir/munged.log" --seed-file="$dir/munged.seed" >>"$dir/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 100); do
    [ -S "$dir/munge.socket" ] && break
    sleep 0.1
done
if [ ! -S "$dir/munge.socket" ]; then
    echo "$0: munged did not start" >&2
    exit 1
fi

# The node as slurmd sees it (CPUs, sockets, cores, threads, memory), under this host's name.
node=$(hostname -s)
hw=$(slurmd -C | head -n 1 | sed -e 's/^NodeName=[^ ]* //' -e 's/ UpTime=.*//')
mkdir -p "$dir/state" "$dir/spool"
cat >"$dir/slurm.conf" <<EOF
ClusterName=proprio-local
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge.socket
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
SwitchType=switch/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
ReturnToService=2
MinJobAge=600
NodeName=$node NodeAddr=127.0.0.1 $hw State=UNKNOWN
PartitionName=local Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$dir/slurm.conf"

slurmctld -D -i -f "$SLURM_CONF" >>"$dir/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -N "$node" -f "$SLURM_CONF" >>"$dir/slurmd.out" 2>&1 &
pids+=($!)

# Up when the node is idle (or mixed/allocated: a job may already run on it).
up=0
for _ in $(seq 120); do
    for pid in "${pids[@]}"; do
        if ! kill -0 "$pid" 2>/dev/null; then
            echo "$0: a daemon exited (pid $pid)" >&2
            exit 1
        fi
    done
    state=$(sinfo -h -n "$node" -o %t 2>/dev/null || true)
    case "$state" in
    idle* | mix* | alloc*)
        up=1
        break
        ;;
    esac
    sleep 0.5
done
if [ "$up" != 1 ]; then
    echo "$0: the node did not come up (state: ${state:-none})" >&2
    sinfo -R >&2 2>/dev/null || true
    exit 1
fi
echo "$0: cluster up in $dir (node $node: $hw)" >&2

set +e
"$@"
status=$?
set -e
exit "$status"
