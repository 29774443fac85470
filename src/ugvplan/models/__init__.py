"""The physical and probabilistic models: the DEM error (:mod:`~ugvplan.models.dem_error`),
the vehicle (:mod:`~ugvplan.models.vehicle`) and its speed on a maneuver
(:mod:`~ugvplan.models.mobility`), the travel times of the Monte Carlo members
(:mod:`~ugvplan.models.travel_times`) and their costs C, D, p_block
(:mod:`~ugvplan.models.costs`), observers (:mod:`~ugvplan.models.observers`), line of
sight (:mod:`~ugvplan.models.visibility`), detection (:mod:`~ugvplan.models.detection`)
and the risk per cell (:mod:`~ugvplan.models.risk`).
"""
