#!/usr/bin/env bash
# The workflow through SLURM on a local one-node cluster: the tiny test config is run once
# with `--cores 2` and once through `--executor slurm` (the profile profiles/slurm), and the
# outputs must be equal. Called by .ci/run after the tests; also usable by hand (as root):
#
#   .ci/slurm_check.sh check   # start, run both, compare, stop (stops even on failure)
#   .ci/slurm_check.sh start   # install slurm-wlm + munge, write slurm.conf, start daemons
#   .ci/slurm_check.sh run     # the two runs and the comparison (daemons must be up)
#   .ci/slurm_check.sh stop    # stop slurmd, slurmctld, munged by their pid files
#
# Where SLURM cannot start (not root, no apt, a container where slurmd cannot run jobs) the
# check is skipped with the reason printed and exit status 0; every step is bounded by
# `timeout`, so it never hangs. A run that fails or outputs that differ fail the check.
#
# The executor plugin is installed into a directory of its own ($PLUGIN_DIR, put on
# PYTHONPATH for the SLURM run only), not into .venv: with the plugin installed, every
# snakemake call on a machine without a SLURM controller is ~9 s slower (docs/cluster.md).
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VENV:-$REPO/.venv}"
WORK="${WORK:-$(mktemp -d /tmp/ugvplan_slurm.XXXXXX)}"
PLUGIN_DIR="${PLUGIN_DIR:-/tmp/ugvplan_slurm_plugin}"
RUN_TIMEOUT="${RUN_TIMEOUT:-900}"
# write_config, snakemake_in, local_run (the local run, reused by .ci/storage_check.sh)
source "$REPO/.ci/runs.sh"

skip() {
    echo "SLURM check skipped: $*"
    exit 0
}

running() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

start() {
    [ "$(id -u)" -eq 0 ] || skip "needs root to install and start slurm-wlm (run as root)"
    if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
        command -v apt-get >/dev/null || skip "slurm-wlm is not installed and there is no apt-get"
        timeout 600 apt-get update -qq || skip "apt-get update failed"
        DEBIAN_FRONTEND=noninteractive timeout 900 apt-get install -y -qq slurm-wlm munge \
            >/dev/null || skip "apt-get install slurm-wlm munge failed"
    fi
    if ! PYTHONPATH="$PLUGIN_DIR" "$VENV/bin/python" -c 'import snakemake_executor_plugin_slurm' \
        2>/dev/null; then
        # --no-deps: the plugin's other requirements (snakemake, numpy, pandas, pyyaml, the
        # snakemake interfaces) are the project's own and already in .venv
        timeout 300 "$VENV/bin/pip" install -q --no-deps --target "$PLUGIN_DIR" \
            'snakemake-executor-plugin-slurm>=2.8,<3' \
            'snakemake-executor-plugin-slurm-jobstep>=0.6,<1' 'throttler>=1.2.2,<2' ||
            skip "pip could not install snakemake-executor-plugin-slurm"
    fi

    mkdir -p /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/slurm /run/munge
    chown slurm:slurm /var/spool/slurmctld /var/log/slurm /run/slurm
    chown munge:munge /run/munge
    [ -s /etc/munge/munge.key ] || runuser -u munge -- /usr/sbin/mungekey --create
    local mem cpus
    cpus=$(nproc)
    # leave a little of the machine's memory to the OS, or slurmd drains the node
    mem=$(awk '/MemTotal/ {print int($2 / 1024 * 0.85)}' /proc/meminfo)
    mkdir -p /etc/slurm
    cat >/etc/slurm/slurm.conf <<EOF
# Minimal single-node SLURM cluster for a local check of the ugvplan workflow
# (written by .ci/slurm_check.sh).
ClusterName=local
SlurmctldHost=localhost
SlurmUser=slurm
AuthType=auth/munge
CredType=cred/munge
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurm/slurmctld.pid
SlurmdPidFile=/run/slurm/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
# no slurmdbd: sacct cannot answer, so the executor polls squeue, which sees finished
# jobs for MinJobAge seconds (the plugin wants >= 3 x its first status-check delay)
MinJobAge=600
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
    running /run/munge/munged.pid || runuser -u munge -- /usr/sbin/munged ||
        skip "munged did not start"
    # -c: a fresh controller state, no jobs left over from an earlier check
    running /run/slurm/slurmctld.pid || /usr/sbin/slurmctld -c || skip "slurmctld did not start"
    sleep 2
    running /run/slurm/slurmd.pid || /usr/sbin/slurmd -N localhost || skip "slurmd did not start"
    local state=""
    for _ in $(seq 30); do
        state=$(timeout 5 sinfo -h -o %t 2>/dev/null || true)
        [ "$state" = idle ] && break
        sleep 1
    done
    [ "$state" = idle ] || skip "the node did not become idle within 30 s (sinfo: '${state:-no answer}')"
    timeout 60 srun -t 1 true || skip "srun could not run a job on the node"
    echo "SLURM is up: $(sinfo -h -o '%P %D node(s) %c CPUs %m MB %t')"
}

run() {
    local t0 rc=0
    local_run || return 1
    write_config "$WORK/slurm"
    t0=$SECONDS
    PYTHONPATH="$PLUGIN_DIR${PYTHONPATH:+:$PYTHONPATH}" snakemake_in "$WORK/slurm" \
        --profile "$REPO/profiles/slurm" --cores "$(nproc)" --slurm-status-command squeue \
        --slurm-init-seconds-before-status-checks 5 >"$WORK/slurm.log" 2>&1 || rc=$?
    echo "SLURM run: exit $rc after $((SECONDS - t0)) s," \
        "$(grep -c 'has been submitted with SLURM jobid' "$WORK/slurm.log" || true) sbatch jobs"
    timeout 10 squeue --states=all -h -o '%i %j %T %M %C %m' | sort -n | tail -40 || true
    if [ "$rc" -ne 0 ]; then
        tail -40 "$WORK/slurm.log"
        echo "the SLURM run failed (log: $WORK/slurm.log)"
        return 1
    fi
    "$VENV/bin/python" "$REPO/.ci/compare_runs.py" "$WORK/local/results" "$WORK/slurm/results"
}

stop() {
    # by the daemons' own pid files, so nothing else on the machine is touched
    local pidfile pid
    for pidfile in /run/slurm/slurmd.pid /run/slurm/slurmctld.pid /run/munge/munged.pid; do
        if running "$pidfile"; then
            pid=$(cat "$pidfile")
            kill "$pid"
            for _ in $(seq 20); do
                kill -0 "$pid" 2>/dev/null || break
                sleep 0.5
            done
            kill -0 "$pid" 2>/dev/null && kill -9 "$pid"
        fi
    done
    return 0
}

case "${1:-}" in
start) start ;;
run) run ;;
stop) stop ;;
check)
    trap stop EXIT
    start
    run
    ;;
*)
    echo "usage: $0 check|start|run|stop" >&2
    exit 2
    ;;
esac
