#!/usr/bin/env bash
# The workflow without a shared file system: the tiny test config is run through
# Snakemake's storage support, `--default-storage-provider fs --default-storage-prefix
# $WORK/store` (snakemake-storage-plugin-fs, which copies with rsync), and its outputs must
# equal a local run's (.ci/compare_runs.py). Every job then reads the local copies of its
# declared inputs (.snakemake/storage/...) and its declared outputs alone are stored: a job
# that read a file it does not declare, or wrote one the others need without declaring it,
# would fail or leave a difference. Called by .ci/run after the SLURM check with the same
# $WORK, so that the SLURM check's local run ($WORK/local) is reused; by hand:
#
#   .ci/storage_check.sh       # (WORK=DIR to reuse a local run in DIR/local)
#
# The config names its inputs (the DEM, the observers) by absolute paths, as the SLURM
# check's does, and the storage provider maps them into the storage too
# ($WORK/store/<absolute path>): they are staged there first. The working directory
# ($WORK/storage) holds only config.yaml and Snakemake's own state; the parse-time checks
# read the inputs where the config names them.
#
# Where the plugin cannot be installed (no pip access, no rsync and no apt) the check is
# skipped with the reason printed and exit status 0; every step is bounded by `timeout`.
# A run that fails or outputs that differ fail the check. The plugin goes into a directory
# of its own ($PLUGIN_DIR, on PYTHONPATH for the storage run only), not into .venv.
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VENV:-$REPO/.venv}"
WORK="${WORK:-$(mktemp -d /tmp/ugvplan_storage.XXXXXX)}"
PLUGIN_DIR="${STORAGE_PLUGIN_DIR:-/tmp/ugvplan_storage_plugin}"
RUN_TIMEOUT="${RUN_TIMEOUT:-600}"
# write_config, snakemake_in, local_run
source "$REPO/.ci/runs.sh"

skip() {
    echo "storage check skipped: $*"
    exit 0
}

install() {
    if ! command -v rsync >/dev/null; then
        [ "$(id -u)" -eq 0 ] || skip "rsync is missing and installing it needs root"
        command -v apt-get >/dev/null || skip "rsync is missing and there is no apt-get"
        timeout 600 apt-get update -qq || skip "apt-get update failed"
        DEBIAN_FRONTEND=noninteractive timeout 600 apt-get install -y -qq rsync >/dev/null ||
            skip "apt-get install rsync failed"
    fi
    if ! PYTHONPATH="$PLUGIN_DIR" "$VENV/bin/python" -c 'import snakemake_storage_plugin_fs' \
        2>/dev/null; then
        # --no-deps: of the plugin's requirements only sysrsync is not the project's own
        # (snakemake-interface-common, -storage-plugins are in .venv; reretry, and toml
        # for sysrsync, are declared but never imported)
        timeout 300 "$VENV/bin/pip" install -q --no-deps --target "$PLUGIN_DIR" \
            'snakemake-storage-plugin-fs>=1.1,<1.2' 'sysrsync>=1.1.1,<2' ||
            skip "pip could not install snakemake-storage-plugin-fs"
    fi
}

run() {
    local t0 rc=0 store="$WORK/store" dir="$WORK/storage"
    local_run || return 1
    rm -rf "$store" "$dir"
    write_config "$dir"
    # the inputs the config names, at the storage's path of each (<prefix>/<absolute path>)
    "$VENV/bin/python" - "$dir/config.yaml" "$store" <<'EOF'
import shutil
import sys
from pathlib import Path

import yaml

config, store = yaml.safe_load(Path(sys.argv[1]).read_text()), Path(sys.argv[2])
for region in config["regions"].values():
    for path in (region["dem"], region["observers"]["file"]):
        target = store / Path(path).relative_to("/")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, target)
EOF
    t0=$SECONDS
    PYTHONPATH="$PLUGIN_DIR${PYTHONPATH:+:$PYTHONPATH}" snakemake_in "$dir" --cores 2 \
        --default-storage-provider fs --default-storage-prefix "$store" \
        >"$WORK/storage.log" 2>&1 || rc=$?
    echo "storage run: exit $rc after $((SECONDS - t0)) s," \
        "$(grep -c '^Finished jobid' "$WORK/storage.log" || true) jobs"
    if [ "$rc" -ne 0 ]; then
        tail -40 "$WORK/storage.log"
        echo "the storage run failed (log: $WORK/storage.log)"
        return 1
    fi
    if [ -e "$dir/results" ]; then
        echo "the storage run wrote $dir/results: outputs must go to the storage only"
        return 1
    fi
    "$VENV/bin/python" "$REPO/.ci/compare_runs.py" "$WORK/local/results" "$store/results"
}

install
run
