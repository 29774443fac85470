"""The terrain graph: the hexagonal lattice (:mod:`~ugvplan.terrain.hexgrid`), the
tessellation of a DEM region into cells, links and maneuvers (:mod:`~ugvplan.terrain.grid`),
slopes (:mod:`~ugvplan.terrain.gradient`), the soil table (:mod:`~ugvplan.terrain.soils`)
and soil polygons (:mod:`~ugvplan.terrain.soilmap`), no-go areas and vector layers
(:mod:`~ugvplan.terrain.areas`) and roads (:mod:`~ugvplan.terrain.roads`).
"""
