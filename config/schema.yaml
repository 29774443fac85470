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
    default: results
    description: folder for all outputs
  root_seed:
    type: integer
    minimum: 0
    default: 20240501
    description: root of every random stream; member k of a region depends only on (root_seed, region name, k)
  members_per_job:
    type: integer
    minimum: 1
    default: 10
    description: Monte Carlo members computed by one job (Snakemake spends ~0.3 s per job and Python start-up ~2 s)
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
  mission:
    type: object
    additionalProperties: false
    description: a start and a goal, each as [x, y] in the DEM CRS or as [lon, lat]
    properties:
      start: {$ref: "#/$defs/point"}
      goal: {$ref: "#/$defs/point"}
      start_lonlat: {$ref: "#/$defs/point"}
      goal_lonlat: {$ref: "#/$defs/point"}
    not:
      anyOf:
        - required: [goal, goal_lonlat]
        - required: [start, start_lonlat]
    allOf:
      - anyOf: [{required: [start]}, {required: [start_lonlat]}]
      - anyOf: [{required: [goal]}, {required: [goal_lonlat]}]
  region:
    type: object
    additionalProperties: false
    required: [dem, missions]
    properties:
      description: {type: string, default: ""}
      dem: {type: string, description: "GeoTIFF DEM in a projected CRS (metres)"}
      bounds:
        type: array
        items: {type: number}
        minItems: 4
        maxItems: 4
        description: "[xmin, ymin, xmax, ymax] in the DEM CRS; omit for the whole DEM"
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
          rmse_m: {type: number, exclusiveMinimum: 0, default: 0.30}
          corr_length_m: {type: number, minimum: 0, default: 0.0}
          model: {enum: [exponential, gaussian, spherical], default: exponential}
      members: {type: integer, minimum: 1, maximum: 10000, default: 40}
      observers:
        type: object
        additionalProperties: false
        default: {}
        description: "either file (points) or auto placement"
        properties:
          file: {type: string}
          crs: {type: string, description: "CRS of x, y in a CSV file (default: the DEM CRS)"}
          auto: {enum: [highest, grid]}
          count: {type: integer, minimum: 1, default: 10}
          band_m: {type: number, minimum: 0, default: 500.0}
          height_m: {type: number, minimum: 0, default: 2.0}
      visibility:
        type: object
        additionalProperties: false
        default: {}
        properties:
          target_height_m: {type: [number, "null"], minimum: 0, default: null, description: "height of the vehicle seen by observers; null = the vehicle file's height_m (HMMWV 1.83 m), else 1.83"}
          curvature: {type: boolean, default: true}
          max_range_m: {type: [number, "null"], exclusiveMinimum: 0, default: null}
          risk_measure: {enum: [R, p_mean, p_any], default: R}
      vehicle: {type: string, default: config/vehicles/hmmwv.yaml}
      planner:
        type: object
        additionalProperties: false
        default: {}
        properties:
          w_risk: {type: number, minimum: 0, default: 1.0}
          w_delay: {type: number, minimum: 0, default: 1.0}
          heuristic: {enum: [euclidean, none], default: euclidean}
          delay_floor_s: {type: number, minimum: 0, default: 0.0}
          sometimes_impassable:
            enum: [forbid, finite_delay]
            default: forbid
            description: "a maneuver impassable in some samples has D = inf: forbid it (F = 0), or take D over the samples where it is passable"
      missions:
        type: object
        minProperties: 1
        propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
        additionalProperties: {$ref: "#/$defs/mission"}
