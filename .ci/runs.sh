# Helpers of the checks that compare a run of the tiny test config with a local one
# (.ci/slurm_check.sh, .ci/storage_check.sh); sourced, with REPO, VENV, WORK and
# RUN_TIMEOUT set. The local run goes to $WORK/local once: a second check with the same
# $WORK reuses it (CI runs both checks with one $WORK).

# The test config with its relative paths made absolute, written to $1/config.yaml.
write_config() {
    mkdir -p "$1"
    "$VENV/bin/python" - "$REPO" "$1" <<'EOF'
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
}

# snakemake on the test config in the working directory $1, with the other arguments.
snakemake_in() {
    local dir=$1
    shift
    (cd "$dir" && timeout "$RUN_TIMEOUT" "$VENV/bin/snakemake" --snakefile "$REPO/Snakefile" \
        --directory "$dir" --configfile "$dir/config.yaml" --replace-workflow-config "$@")
}

# The local run ($WORK/local/results), unless an earlier check of this $WORK made it
# ($WORK/local.done is written when it succeeds).
local_run() {
    if [ -e "$WORK/local.done" ]; then
        echo "local run: reused ($WORK/local)"
        return 0
    fi
    local t0=$SECONDS
    rm -rf "$WORK/local"
    write_config "$WORK/local"
    snakemake_in "$WORK/local" --cores 2 --quiet >"$WORK/local.log" 2>&1 || {
        tail -30 "$WORK/local.log"
        echo "the local run failed (log: $WORK/local.log)"
        return 1
    }
    touch "$WORK/local.done"
    echo "local run: $((SECONDS - t0)) s"
}
