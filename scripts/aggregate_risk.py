"""Rule aggregate_risk: R, p_mean, p_any, n_mean per cell; convergence data and figure.

The member batches are read one at a time (the memory of one batch, whatever the number
of members).
"""

import pandas as pd

from ugvplan.errors import InputError
from ugvplan.figures.convergence import plot_convergence
from ugvplan.files import write_table
from ugvplan.risk import RiskAccumulator
from ugvplan.workflow import rule_logging

with rule_logging(snakemake.log[0], "ugvplan.risk") as log:
    i = snakemake.input
    draws = pd.concat([pd.read_parquet(f) for f in i.draws], ignore_index=True)
    per_member = draws.groupby("member").size()
    if per_member.nunique() != 1:
        raise InputError(
            f"{', '.join(map(str, i.draws))}: the members drew different numbers of observers "
            f"({per_member.to_dict()}), so the batches come from different observer "
            "settings; delete the region's members folder and run the workflow again"
        )
    n_obs = int(per_member.iloc[0])
    acc, cells, last = None, None, -1
    for path in i.visibility:  # batches in member order, as the rule lists them
        vis = pd.read_parquet(path, columns=["member", "cell", "n_detect", "p_detect"])
        n_detect = vis.pivot(index="member", columns="cell", values="n_detect").sort_index()
        p_detect = vis.pivot(index="member", columns="cell", values="p_detect").sort_index()
        del vis
        if n_detect.index.min() <= last:
            raise InputError(
                f"{path}: members {n_detect.index.min()}..{n_detect.index.max()} come after "
                f"member {last}; the batches must be given in member order"
            )
        last = int(n_detect.index.max())
        if acc is None:
            cells = n_detect.columns.to_numpy()
            acc = RiskAccumulator(cells.size, n_obs)
        elif not (n_detect.columns.to_numpy() == cells).all():
            raise InputError(
                f"{path}: its members cover other cells than the first batch's; delete the "
                "region's members folder and run the workflow again"
            )
        acc.add(n_detect.to_numpy(), p_detect=p_detect.to_numpy())
    risk = acc.risk()
    risk["cell"] = cells
    log.info(
        "%d members, %d cells, %d observers per member; mean R %.3f, p_mean %.3f, p_any %.3f",
        acc.n_members,
        cells.size,
        n_obs,
        risk.R.mean(),
        risk.p_mean.mean(),
        risk.p_any.mean(),
    )
    write_table(risk, snakemake.output.risk)
    conv = acc.convergence()
    write_table(conv, snakemake.output.convergence)
    plot_convergence(conv, snakemake.output.figure)
