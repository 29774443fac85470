"""Sub-commands of the ``ugvplan`` command line (one module each, see :mod:`ugvplan.cli`)."""
