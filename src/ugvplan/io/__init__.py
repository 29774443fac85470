"""Files in and out: atomic writers and tables (:mod:`~ugvplan.io.files`), DEM rasters
(:mod:`~ugvplan.io.raster`) and their preparation from tiles in any CRS
(:mod:`~ugvplan.io.dem_prepare`), missions files (:mod:`~ugvplan.io.missions_file`) and
the route exports to GPX, KML and waypoints (:mod:`~ugvplan.io.route_export`).

The subpackages' ``__init__`` modules import nothing: import the module you need.
"""
