$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  ugvplan workflow configuration. Every object rejects unknown keys, so a misspelled key
  is an error, not a silently ignored setting. Defaults are filled in when missing.
type: object
additionalProperties: false
required: [regions]
properties:
  results:
    type: string
    minLength: 1
    pattern: "^[^{}]*$"
    x-pattern-message: "the folder name has { or }, which Snakemake reads as wildcards; choose a name without braces (any other character works: spaces, quotes, $)"
    default: results
    description: folder for all outputs; any name without { or } (relative to the working directory)
  root_seed:
    type: integer
    minimum: 0
    default: 20240501
    description: root of every random stream; member k of a region depends only on (root_seed, region name, k)
  members_per_job:
    type: integer
    minimum: 1
    default: 20
    description: Monte Carlo members computed by one job (Snakemake spends ~0.3 s per job and Python start-up ~2 s)
  keep_member_times:
    type: boolean
    default: false
    description: also write the raw dry/wet time of every maneuver on every member (members/b{batch}/times.parquet; 8 bytes per maneuver and member)
  regions:
    type: object
    minProperties: 1
    propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
    additionalProperties: {$ref: "#/$defs/region"}
$defs:
  point:
    type: array
    items: {type: number}
    minItems: 2
    maxItems: 2
  points:
    type: array
    minItems: 1
    items: {$ref: "#/$defs/point"}
  mission:
    type: object
    additionalProperties: false
    description: "a start and a goal, each as [x, y] in the DEM CRS or as [lon, lat] (the _lonlat keys); optionally via points driven through in order (one leg per stretch), and goal_any, several goals of which the plan reaches the cheapest, instead of goal"
    properties:
      start: {$ref: "#/$defs/point"}
      goal: {$ref: "#/$defs/point"}
      start_lonlat: {$ref: "#/$defs/point"}
      goal_lonlat: {$ref: "#/$defs/point"}
      via: {$ref: "#/$defs/points", description: "[[x, y], ...] in the DEM CRS, driven through in this order"}
      via_lonlat: {$ref: "#/$defs/points", description: "via points as [[lon, lat], ...]"}
      goal_any: {$ref: "#/$defs/points", description: "[[x, y], ...]: plan to the cheapest of these goals (instead of goal)"}
      goal_any_lonlat: {$ref: "#/$defs/points", description: "goal_any as [[lon, lat], ...]"}
    not:
      anyOf:
        - required: [goal, goal_lonlat]
        - required: [start, start_lonlat]
        - required: [via, via_lonlat]
        - required: [goal_any, goal_any_lonlat]
        - required: [goal, goal_any]
        - required: [goal, goal_any_lonlat]
        - required: [goal_lonlat, goal_any]
        - required: [goal_lonlat, goal_any_lonlat]
    allOf:
      - anyOf: [{required: [start]}, {required: [start_lonlat]}]
      - anyOf: [{required: [goal]}, {required: [goal_lonlat]}, {required: [goal_any]}, {required: [goal_any_lonlat]}]
  region:
    type: object
    additionalProperties: false
    required: [dem]
    anyOf: [{required: [missions]}, {required: [missions_file]}]
    properties:
      description: {type: string, default: ""}
      dem:
        description: "a GeoTIFF DEM, a list of tiles or glob patterns; any CRS (geographic tiles are mosaicked and reprojected to their UTM zone, or to dem_crs)"
        oneOf:
          - {type: string}
          - {type: array, items: {type: string}, minItems: 1}
      dem_crs: {type: string, description: "CRS of the prepared DEM (projected, metres), e.g. EPSG:32611; default the UTM zone"}
      bounds:
        type: array
        items: {type: number}
        minItems: 4
        maxItems: 4
        description: "[xmin, ymin, xmax, ymax] in the DEM CRS; omit for the whole DEM"
      bounds_lonlat:
        type: array
        items: {type: number}
        minItems: 4
        maxItems: 4
        description: "[west, south, east, north] in WGS 84 degrees, instead of bounds"
      region_file: {type: string, description: "polygon file (GPKG/GeoJSON) instead of bounds"}
      spacing_m: {type: number, exclusiveMinimum: 0, default: 30.0}
      connectivity: {enum: [6, 12], default: 12}
      max_turn_deg: {type: number, exclusiveMinimum: 0, maximum: 180, default: 90.0}
      soil:
        type: object
        additionalProperties: false
        default: {}
        properties:
          class: {type: string, default: ML, description: "one class for the whole region (ignored when file is given)"}
          file: {type: string, description: "soil polygons (GPKG/GeoJSON) or a raster of class codes"}
          field: {type: string, description: "class column of the polygon file"}
          codes:
            type: object
            description: "raster code -> class id, for a soil raster"
            additionalProperties: {type: string}
          table: {type: string, default: config/soils/uscs.csv}
      dem_error:
        type: object
        additionalProperties: false
        default: {}
        properties:
          source:
            type: string
            description: "DEM product whose published accuracy gives rmse_m and corr_length_m (ugvplan.models.dem_error.PRESETS: srtm_1arcsec, srtm_3arcsec, copernicus_glo30, usgs_3dep_1_3arcsec, usgs_3dep_1arcsec, lidar); rmse_m and corr_length_m given here win"
          rmse_m: {type: number, exclusiveMinimum: 0, description: "sigma of the DEM error, metres; default the source's, else 0.30"}
          corr_length_m:
            type: [number, "null"]
            minimum: 0
            default: null
            description: "correlation length of the error field; null = the source's, else max(3 DEM pixels, spacing_m); 0 = independent per pixel (lowers visibility along grazing sight lines)"
          model: {enum: [exponential, gaussian, spherical], default: exponential}
      members:
        type: integer
        minimum: 1
        maximum: 5000
        default: 40
        description: "Monte Carlo members (perturbed DEMs); at most 5000: more would run for days (a member costs about 26 s of line of sight and speed model on a 700 km² region, bench/scale.py: 36 core-hours for 5000), and the sampling error of a blocking probability is below 0.01 already"
      observers:
        type: object
        additionalProperties: false
        default: {}
        description: "fixed observers (file or auto placement) and/or candidate posts drawn per member"
        properties:
          file: {type: string, description: "points (CSV x, y or GPKG/GeoJSON); optional columns height_m, max_range_m, azimuth_deg, fov_deg"}
          crs: {type: string, description: "CRS of x, y in a CSV file (default: the DEM CRS)"}
          auto: {enum: [highest, grid]}
          count: {type: integer, minimum: 1, default: 10}
          band_m: {type: number, minimum: 0, default: 500.0}
          height_m: {type: number, minimum: 0, default: 2.0}
          candidates:
            type: object
            additionalProperties: false
            required: [file, count]
            description: "where observers may be: each member draws count of them (points by weight without replacement, polygons uniformly over area)"
            properties:
              file: {type: string}
              count: {type: integer, minimum: 1}
              weight_field: {type: string}
              crs: {type: string, description: "CRS of x, y in a CSV file"}
          detection:
            type: object
            additionalProperties: false
            default: {}
            description: "probability of detection in line of sight at distance d: none (1) or logistic 1 / (1 + (d / d50_m)^slope)"
            properties:
              model: {enum: [none, logistic], default: none}
              d50_m: {type: [number, "null"]}
              slope: {type: number, default: 2.0}
      visibility:
        type: object
        additionalProperties: false
        default: {}
        properties:
          target_height_m: {type: [number, "null"], minimum: 0, default: null, description: "height of the vehicle seen by observers; null = the vehicle file's height_m (HMMWV 1.83 m), else 1.83"}
          curvature: {type: boolean, default: true}
          max_range_m: {type: [number, "null"], exclusiveMinimum: 0, default: null, description: "range of the observers without their own max_range_m column (null = unlimited)"}
      vehicle: {type: string, default: config/vehicles/hmmwv.yaml}
      speed_model:
        type: object
        additionalProperties: false
        default: {}
        description: "constants of the speed model (defaults in ugvplan.models.mobility.ModelParams and docs/models/speed.md)"
        properties:
          k_s: {type: number, exclusiveMinimum: 0}
          slip_model: {enum: [brixius_exp, none]}
          k_lat: {type: number, exclusiveMinimum: 0}
          k_roll: {type: number, exclusiveMinimum: 0}
          a_cap_g: {type: [number, "null"], exclusiveMinimum: 0}
          d_stop_m: {type: number, exclusiveMinimum: 0}
          t_r_s: {type: number, minimum: 0}
          tau: {type: number, exclusiveMinimum: 0, maximum: 1}
          beta_adjacency_max: {type: number, minimum: 0, maximum: 180}
          grade_max: {type: [number, "null"], exclusiveMinimum: 0}
          side_slope_max: {type: [number, "null"], exclusiveMinimum: 0}
          v_max_mps: {type: [number, "null"], exclusiveMinimum: 0}
          grade_limit_downhill: {type: boolean}
          bank_mode: {enum: [worst]}
          convention: {enum: [cell_crossing, exit_link]}
      planner:
        type: object
        additionalProperties: false
        default: {}
        description: "how the plan is made (defaults in ugvplan.plan.planner.PlannerOptions and docs/models/planner.md)"
        properties:
          risk_model: {enum: [exposure, thesis], description: "exposure: cost C (1 + exposure_weight p + block_price p_block); thesis: cost C (1 + block_price p_block), F = (1 - p_block)(1 - R)^w_risk / W(D)"}
          risk_measure: {enum: [R, p_mean, p_any, n_mean], description: "the per-cell risk that feeds the planner (default p_any; n_mean, the expected number of observers in view, adds over observers as detection hazards do)"}
          exposure_weight: {type: number, description: "seconds of travel accepted to avoid one second in view (>= 0)"}
          tradeoff_weights: {type: array, items: {type: number}, description: "the exposure weights of the trade-off sweep (with 0, no repeats)"}
          sometimes_impassable: {enum: [block_probability, forbid], description: "plan through maneuvers impassable in some samples with a preference falling with p_block, or forbid them"}
          max_block_probability: {type: number, description: "maneuvers impassable in a larger share of the samples are forbidden, in (0, 1]"}
          block_price: {type: number, description: "a maneuver costs beta p_block C more (>= 0)"}
          delay_floor_s: {type: number, minimum: 0, description: "floor on D in the waiting term (> 0 under block_probability)"}
          delay_ref_s: {type: number, exclusiveMinimum: 0, description: "reference delay of the waiting term when w_delay != 1"}
          w_risk: {type: number, minimum: 0}
          w_delay: {type: number, minimum: 0}
          heuristic: {enum: [euclidean, none]}
          wet_probability: {type: number, minimum: 0, maximum: 1, description: "the prior P(wet) of the soil: weighs the states in the pooled costs, is the belief the vehicle starts with and the evaluation's default wet_probability (default 0.5)"}
      evaluation:
        type: object
        additionalProperties: false
        default: {}
        description: "held-out evaluation of every mission's strategies (defaults in ugvplan.evaluation.evaluate.EvaluationSettings)"
        properties:
          realizations: {type: integer, maximum: 10000, description: "held-out terrains per mission (0 = off); at most 10000: more would run for days (a realization costs about 12 s on a 700 km² region, bench/scale.py: 33 core-hours per mission for 10000), and the sampling error of an arrival rate is below 0.005 already"}
          wet_probability: {type: number, minimum: 0, maximum: 1, description: "probability of wet soil (uniform) or wet share of the area (patchy) in the realizations, in [0, 1] (default: planner.wet_probability)"}
          wetness: {enum: [uniform, patchy]}
          wet_corr_length_m: {type: number, exclusiveMinimum: 0}
          max_time_factor: {type: number, exclusiveMinimum: 1, description: "a run slower than this many times the oracle's time has failed; a failed run counts as this many times the oracle's time in the failure-counted time"}
          sensing_radius_m: {type: number, minimum: 0, description: "the vehicle learns the realized time and passability of every maneuver whose crossed cell lies within this distance (and always those leaving its node); 0 = its node only (default 50)"}
          detection_rates_per_s:
            type: array
            minItems: 1
            items: {type: number, exclusiveMinimum: 0}
            description: "detection rates per observer-second at which P(detected) = 1 - exp(-r * sum t * n) is reported (default 1/600, 1/300, 1/60, 1/30)"
          stream: {enum: [test, validation], description: "which realization stream: test (reported) or validation (for choosing defaults)"}
          tradeoff_realizations: {type: integer, minimum: 0, description: "validation realizations on which each weight of the trade-off sweep is evaluated (0 = off; default 20)"}
          last_resort: {enum: [pooled, soil_state], description: "the arcs a strategy's last resort may use: passable in some planning sample of that soil for a strategy that knows the soil (soil_state, default), or of either soil (pooled)"}
          truth:
            type: object
            additionalProperties: false
            description: "what the realizations are drawn from where it differs from the planner's models (ugvplan.evaluation.truth)"
            properties:
              dem_error:
                type: object
                additionalProperties: false
                properties:
                  rmse_m: {type: number, minimum: 0}
                  corr_length_m: {type: number, minimum: 0}
                  model: {enum: [exponential, gaussian, spherical]}
              observers:
                type: object
                additionalProperties: false
                properties:
                  position_jitter_m: {type: number, minimum: 0, description: "std of each axis of an observer's true position offset, metres"}
                  heading_jitter_deg: {type: number, minimum: 0, description: "std of a sector's true heading offset, degrees"}
                  drop_share: {type: number, minimum: 0, exclusiveMaximum: 1, description: "share of the planner's observers absent in a realization"}
                  extra:
                    type: object
                    additionalProperties: false
                    required: [count]
                    description: "observers the planner does not know, placed like auto: highest"
                    properties:
                      auto: {enum: [highest]}
                      count: {type: integer, minimum: 1}
                      band_m: {type: number, minimum: 0}
                      min_separation_m: {type: number, exclusiveMinimum: 0}
              soil:
                type: object
                additionalProperties: false
                properties:
                  wet_probability: {type: number, minimum: 0, maximum: 1}
                  wetness: {enum: [uniform, patchy]}
                  wet_corr_length_m: {type: number, exclusiveMinimum: 0}
              speed_model: {type: object, description: "keys of the speed model the realizations are driven with"}
      no_go:
        type: object
        additionalProperties: false
        required: [files]
        description: "polygon layers (any CRS) of areas the vehicle must not enter"
        properties:
          files: {type: array, items: {type: string}, minItems: 1}
          buffer_m: {type: number, minimum: 0, default: 0.0}
      roads:
        type: object
        additionalProperties: false
        required: [file, class_field, classes]
        description: "a line layer (any CRS) of roads and trails; links that follow one get its class speed"
        properties:
          file: {type: string}
          class_field: {type: string}
          classes:
            type: object
            minProperties: 1
            additionalProperties:
              type: object
              additionalProperties: false
              properties:
                speed_kmh: {type: number}
          tolerance_m: {type: [number, "null"], exclusiveMinimum: 0, default: null, description: "null = half the spacing"}
          surface: {type: string, default: G, description: "soil class whose traction road links use"}
      missions:
        type: object
        minProperties: 1
        propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
        additionalProperties: {$ref: "#/$defs/mission"}
      missions_file: {type: string, description: "CSV/GPKG/GeoJSON of start/goal pairs, planned and evaluated in groups of missions_per_job missions, one job per group"}
      missions_per_job:
        type: integer
        minimum: 1
        description: "missions of missions_file planned (and evaluated, mapped) by one job: the file's missions in their order, in groups of at most this many (batch/g<group>/); the groups run in parallel on a cluster. Default: 50, or fewer when a job of 50 would not fit in the memory a job may use"
      missions_crs: {type: string, description: "CRS of the x/y columns of a missions CSV (default the DEM CRS)"}
