"""Rule region_settings: what a region's evaluation needs besides its tables
(``results/<region>/region.json``), for the rule and for ``ugvplan evaluate``."""

from ugvplan.files import write_json
from ugvplan.workflow import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.workflow"):
    write_json(dict(snakemake.params.settings), snakemake.output[0])
