#!/usr/bin/env bash
# Reproduce the local SLURM check of docs/cluster.md: a one-node SLURM cluster on this
# machine (Debian, run as root), the test config run through profiles/slurm, then stop.
# Not used by the tests or CI.
#
#   bench/slurm_local.sh start   # apt-get slurm-wlm, write /etc/slurm/slurm.conf, start daemons
#   bench/slurm_local.sh run     # tiny test config through the SLURM executor in a temp dir
#   bench/slurm_local.sh stop    # stop slurmd, slurmctld, munged
#   bench/slurm_local.sh all     # start, run, stop (stops even when the run fails)
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VENV:-$REPO/.venv}"
RUN_DIR="${RUN_DIR:-}"

running() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

start() {
    if ! command -v slurmctld >/dev/null; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm >/dev/null
    fi
    "$VENV/bin/pip" install -q 'snakemake-executor-plugin-slurm>=2.8,<3'

    mkdir -p /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/slurm /run/munge
    chown slurm:slurm /var/spool/slurmctld /var/log/slurm /run/slurm
    chown munge:munge /run/munge
    [ -s /etc/munge/munge.key ] || runuser -u munge -- /usr/sbin/mungekey --create
    local mem cpus
    cpus=$(nproc)
    # leave a little of the machine's memory to the OS, or slurmd drains the node
    mem=$(awk '/MemTotal/ {print int($2 / 1024 * 0.85)}' /proc/meminfo)
    cat >/etc/slurm/slurm.conf <<EOF
# Minimal single-node SLURM cluster for a local check of the ugvplan workflow
# (written by bench/slurm_local.sh).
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
    running /run/munge/munged.pid || runuser -u munge -- /usr/sbin/munged
    running /run/slurm/slurmctld.pid || /usr/sbin/slurmctld
    sleep 2
    running /run/slurm/slurmd.pid || /usr/sbin/slurmd -N localhost
    for _ in $(seq 30); do
        sinfo -h -o %t 2>/dev/null | grep -qx idle && break
        sleep 1
    done
    sinfo
    srun -t 1 hostname
}

run() {
    local dir="${RUN_DIR:-$(mktemp -d /tmp/ugvplan_slurm.XXXXXX)}"
    mkdir -p "$dir"
    "$VENV/bin/python" - "$REPO" "$dir" <<'EOF'
import sys
from pathlib import Path

import yaml

repo, workdir = Path(sys.argv[1]), Path(sys.argv[2])
config = yaml.safe_load((repo / "config/test/config.yaml").read_text())
region = config["regions"]["tiny"]
region["dem"] = str(repo / region["dem"])
region["observers"]["file"] = str(repo / region["observers"]["file"])
(workdir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
EOF
    cd "$dir"
    local t0=$SECONDS rc=0
    "$VENV/bin/snakemake" --snakefile "$REPO/Snakefile" --directory "$dir" \
        --configfile "$dir/config.yaml" --replace-workflow-config \
        --profile "$REPO/profiles/slurm" \
        --slurm-status-command squeue --slurm-init-seconds-before-status-checks 5 \
        2>&1 | tee "$dir/snakemake.log" || rc=$?
    echo "snakemake exit $rc after $((SECONDS - t0)) s in $dir"
    echo "sbatch submissions: $(grep -c 'has been submitted with SLURM jobid' "$dir/snakemake.log" || true)"
    squeue --states=all -o '%i|%j|%T|%M|%C|%m'
    test -s "$dir/results/tiny/plans/across/summary.json"
    return "$rc"
}

stop() {
    # by the daemons' own pid files, so nothing else on the machine is touched
    local pidfile
    for pidfile in /run/slurm/slurmd.pid /run/slurm/slurmctld.pid /run/munge/munged.pid; do
        if [ -s "$pidfile" ] && kill -0 "$(cat "$pidfile")" 2>/dev/null; then
            local pid
            pid=$(cat "$pidfile")
            kill "$pid"
            for _ in $(seq 20); do
                kill -0 "$pid" 2>/dev/null || break
                sleep 0.5
            done
        fi
    done
}

case "${1:-}" in
start) start ;;
run) run ;;
stop) stop ;;
all)
    trap stop EXIT
    start
    run
    ;;
*)
    echo "usage: $0 start|run|stop|all" >&2
    exit 2
    ;;
esac
