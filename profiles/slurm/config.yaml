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
# Every heavy rule declares its threads and its mem_mb, the latter estimated from the
# region's size (ugvplan.workflow.job_memory_mb: cells and maneuvers, members per job);
# the executor turns them into --cpus-per-task and --mem. These defaults fill in the rest
# (sbatch -t in minutes). Do not add cpus_per_task here: it would override the rules'
# threads. Add slurm_partition=NAME and/or slurm_account=NAME here, or on the command
# line (--default-resources runtime=60 slurm_partition=NAME), if the cluster has no
# default partition or account.
default-resources:
  runtime: 60
# Small jobs travel together so that a cluster is not flooded: the member batches of a
# region (visibility and travel times, 20 members each by default) go four to a SLURM job,
# and the missions (plan + evaluation) four to a job as well.
group-components:
  - members=4
  - mission=4
# Site-specific settings (uncomment as needed):
# slurm-status-command: squeue   # clusters without slurmdbd, where `sacct` fails
# slurm-logdir: /scratch/USER/ugvplan-slurm-logs
# slurm-keep-successful-logs: true
