#!/usr/bin/env bash
# A one-node Slurm cluster in a folder, without systemd: munged (as the munge user), slurmctld
# and slurmd (as root), all started here and stopped by their PIDs.
#
#   source tests/slurm/cluster.sh
#   cluster_start DIR     # writes DIR/slurm.conf, starts the daemons, exports SLURM_CONF
#   cluster_stop          # stops the daemons this started (by PID) and removes DIR's state
#
# Settings that make Slurm 22.05 run in a plain container: process tracking by parent PID
# (proctrack/linuxproc) and no task plugin (task/none), so no cgroup.conf and no cgroup
# mounts are needed; CR_Core so that array tasks of one CPU each run side by side.
# cluster_start returns non-zero with a reason on stderr when a daemon cannot be started.

CLUSTER_PIDS=()
CLUSTER_DIR=""

cluster_free_port() {
    # A TCP port nothing listens on, from a range Slurm's defaults (6817-6819) stay out of.
    local p
    for p in $(seq "$1" $(( $1 + 200 ))); do
        if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then
            echo "$p"
            return 0
        fi
    done
    return 1
}

cluster_wait() {
    # cluster_wait SECONDS CMD...: run CMD until it succeeds, at most SECONDS.
    local t=$1
    shift
    for _ in $(seq 1 $(( t * 4 ))); do
        if "$@" >/dev/null 2>&1; then return 0; fi
        sleep 0.25
    done
    return 1
}

cluster_start() {
    CLUSTER_DIR=$(realpath -m "$1")
    mkdir -p "$CLUSTER_DIR"/{state,spool,log}
    local host cpus mem ctl_port d_port
    host=$(hostname -s)
    cpus=$(nproc)
    mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
    ctl_port=$(cluster_free_port 16817) || { echo "no free port for slurmctld" >&2; return 1; }
    d_port=$(cluster_free_port $(( ctl_port + 1 ))) || { echo "no free port for slurmd" >&2; return 1; }

    # munge: the daemon Slurm authenticates through. Reuse one that answers already.
    if ! munge -n </dev/null >/dev/null 2>&1; then
        if ! id munge >/dev/null 2>&1 || [ ! -f /etc/munge/munge.key ]; then
            echo "munge is not installed (Debian: apt-get install munge)" >&2
            return 1
        fi
        mkdir -p /run/munge /var/log/munge /var/lib/munge
        chown munge:munge /run/munge /var/log/munge /var/lib/munge /etc/munge /etc/munge/munge.key
        chmod 0755 /run/munge
        chmod 0700 /etc/munge /var/log/munge /var/lib/munge
        chmod 0400 /etc/munge/munge.key
        runuser -u munge -- /usr/sbin/munged --pid-file=/run/munge/chrono-test.pid \
            || { echo "munged did not start" >&2; return 1; }
        cluster_wait 10 test -s /run/munge/chrono-test.pid || { echo "munged wrote no PID file" >&2; return 1; }
        CLUSTER_PIDS+=("$(cat /run/munge/chrono-test.pid)")
        cluster_wait 10 munge -n || { echo "munged does not answer" >&2; return 1; }
    fi

    cat >"$CLUSTER_DIR/slurm.conf" <<CONF
ClusterName=chrono-test
SlurmctldHost=$host
SlurmctldPort=$ctl_port
SlurmdPort=$d_port
AuthType=auth/munge
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$CLUSTER_DIR/state
SlurmdSpoolDir=$CLUSTER_DIR/spool
SlurmctldPidFile=$CLUSTER_DIR/slurmctld.pid
SlurmdPidFile=$CLUSTER_DIR/slurmd.pid
SlurmctldLogFile=$CLUSTER_DIR/log/slurmctld.log
SlurmdLogFile=$CLUSTER_DIR/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
# Time between SIGTERM and SIGKILL of a cancelled job: enough for a run to save its state.
KillWait=60
SchedulerParameters=defer_batch
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=chrono Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF="$CLUSTER_DIR/slurm.conf"
    /usr/sbin/slurmctld -f "$SLURM_CONF" || { echo "slurmctld did not start (log: $CLUSTER_DIR/log/slurmctld.log)" >&2; return 1; }
    cluster_wait 15 test -s "$CLUSTER_DIR/slurmctld.pid" || { echo "slurmctld wrote no PID file" >&2; return 1; }
    CLUSTER_PIDS+=("$(cat "$CLUSTER_DIR/slurmctld.pid")")
    /usr/sbin/slurmd -f "$SLURM_CONF" || { echo "slurmd did not start (log: $CLUSTER_DIR/log/slurmd.log)" >&2; return 1; }
    cluster_wait 15 test -s "$CLUSTER_DIR/slurmd.pid" || { echo "slurmd wrote no PID file" >&2; return 1; }
    CLUSTER_PIDS+=("$(cat "$CLUSTER_DIR/slurmd.pid")")
    cluster_wait 30 bash -c "sinfo -h -o %T | grep -qE '^(idle|mixed|allocated)'" \
        || { echo "the node did not come up: $(sinfo -h -o '%T %E' 2>&1) (logs: $CLUSTER_DIR/log)" >&2; return 1; }
}

cluster_steps() {
    # PIDs of the slurmstepd processes of this cluster (they outlive slurmd when a job's
    # completion is still being reported): those whose environment names this slurm.conf.
    local p
    for p in $(pgrep -x slurmstepd); do
        if tr '\0' '\n' <"/proc/$p/environ" 2>/dev/null | grep -qx "SLURM_CONF=$CLUSTER_DIR/slurm.conf"; then
            echo "$p"
        fi
    done
}

cluster_stop() {
    local pid
    # Newest first: job steps still reporting (their jobs are done or cancelled), slurmd,
    # slurmctld, then munged if this started it.
    if [ -n "$CLUSTER_DIR" ]; then
        CLUSTER_PIDS+=($(cluster_steps))
    fi
    for (( i=${#CLUSTER_PIDS[@]}-1; i>=0; i-- )); do
        pid=${CLUSTER_PIDS[$i]}
        kill "$pid" 2>/dev/null || true
        for _ in $(seq 1 40); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
        kill -9 "$pid" 2>/dev/null || true
    done
    CLUSTER_PIDS=()
    rm -f /run/munge/chrono-test.pid
    if [ -n "$CLUSTER_DIR" ]; then rm -rf "$CLUSTER_DIR"/{state,spool}; fi
}
