"""Rule aggregate_risk: R, p_mean, p_any, n_mean per cell; convergence data and figure."""

from ugvplan.figures.convergence import plot_convergence
from ugvplan.io.files import table_rows
from ugvplan.models.risk import write_risk
from ugvplan.workflow.runtime import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.models.risk") as log:
    i, o = snakemake.input, snakemake.output
    # batches in member order, as the rule lists them
    # each batch holds one row per member and cell of the graph
    risk, conv, acc = write_risk(
        i.visibility, i.draws, o.risk, o.convergence, table_rows(i.cells, ["cell"])
    )
    log.info(
        "%d members, %d cells, %d observers per member; mean R %.3f, p_mean %.3f, p_any %.3f",
        acc.n_members,
        len(risk),
        acc.n_observers,
        risk.R.mean(),
        risk.p_mean.mean(),
        risk.p_any.mean(),
    )
    plot_convergence(conv, o.figure)
