# Snakemake profile for running ugvplan on a SLURM cluster through
# snakemake-executor-plugin-slurm (>=2.8,<3; see docs/cluster.md).
# Use: snakemake --profile profiles/slurm [--configfile ...] [targets]
# Every job of the workflow becomes one sbatch job; the Snakemake process itself stays on
# the login node (or in a small job of its own) and polls SLURM for the job states.
executor: slurm
# at most this many SLURM jobs queued or running at once
jobs: 50
# outputs written on one node may take a while to show up on the shared file system
latency-wait: 60
# re-run a failed job once before giving up (transient node or file system errors)
retries: 1
rerun-incomplete: true
printshellcmds: true
# No rule declares threads or resources, so every job gets these defaults; they become
# sbatch -t (minutes), --mem (MB) and --cpus-per-task. The largest job of `make run`
# (the three regions of config/config.yaml) peaks at 1.4 GB RSS (aggregate_costs, see
# results/*/benchmarks/); raise mem_mb for bigger regions or more members per job.
# Add slurm_partition=NAME and/or slurm_account=NAME here, or on the command line
# (--default-resources runtime=60 mem_mb=4000 cpus_per_task=1 slurm_partition=NAME),
# if the cluster has no default partition or account.
default-resources:
  runtime: 60
  mem_mb: 4000
  cpus_per_task: 1
# Site-specific settings (uncomment as needed):
# slurm-status-command: squeue   # clusters without slurmdbd, where `sacct` fails
# slurm-logdir: /scratch/USER/ugvplan-slurm-logs
# slurm-keep-successful-logs: true
