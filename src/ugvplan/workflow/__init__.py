"""Support for the Snakemake workflow, split by when it runs.

* :mod:`ugvplan.workflow.config`: the configuration checks, at parse time (the Snakefile);
  they build each region's :class:`ugvplan.settings.RegionSettings`.
* :mod:`ugvplan.workflow.resources`: the memory model of the jobs, at parse time.
* :mod:`ugvplan.workflow.digests`: the code digests that re-run a rule when the package
  code it uses changes, at parse time.
* :mod:`ugvplan.workflow.runtime`: what a job script needs (logging, error prefixes); the
  only part a job imports, so a job loads neither jsonschema nor the checks.

This ``__init__`` imports nothing, so that importing the runtime stays light.
"""
