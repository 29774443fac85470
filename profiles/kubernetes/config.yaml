# Snakemake profile for running ugvplan on Kubernetes, without a shared file system,
# through snakemake-executor-plugin-kubernetes (0.5.x) and an S3 bucket as the storage
# (snakemake-storage-plugin-s3). NOT TESTED: no Kubernetes cluster or bucket was at hand
# (docs/cluster.md, "Without a shared file system", says what was tested: the same
# workflow through the fs storage provider, in CI).
# Use: snakemake --profile profiles/kubernetes [--configfile ...] [targets]
# Every job becomes one pod; each pod fetches its declared inputs from the bucket, runs
# the job and uploads its declared outputs. Credentials: ~/.aws/credentials, or the
# environment variables SNAKEMAKE_STORAGE_S3_ACCESS_KEY and SNAKEMAKE_STORAGE_S3_SECRET_KEY.
executor: kubernetes
# at most this many pods at once
jobs: 50
# every input and output in the bucket (the config's relative paths, results/ included,
# under this prefix)
default-storage-provider: s3
default-storage-prefix: s3://CHANGE-ME/ugvplan
# storage-s3-endpoint-url: https://minio.example.org   # an S3-compatible store, not AWS
# An image with the project installed (`pip install .`), the same Snakemake version as
# the submitting one and snakemake-storage-plugin-s3: the pods run the jobs with it.
container-image: CHANGE-ME/ugvplan:latest
kubernetes-namespace: default
# re-run a failed job once before giving up (a preempted node, a transient storage error)
retries: 1
rerun-incomplete: true
printshellcmds: true
# Every heavy rule declares its threads and its mem_mb (estimated from the region's
# size); the executor turns them into the pod's CPU and memory requests.
# Small jobs travel together, as in profiles/slurm: four member batches of a region to a
# pod, and four missions (plan + evaluation) to a pod.
group-components:
  - members=4
  - mission=4
