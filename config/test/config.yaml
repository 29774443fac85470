# The small test configuration that CI runs (tests/workflow/test_workflow.py): a 150 m crop of the
# lidar tile, 4 members in 2 jobs, 2 observers, one mission. Paths are relative to the
# repository; the test runs it with `--configfile config/test/config.yaml
# --replace-workflow-config` in a temporary working directory.
results: results
root_seed: 7
members_per_job: 2
regions:
  tiny:
    description: 150 m crop of the Minnesota lidar tile
    dem: data/mn_lidar_dem_1m.tif
    bounds: [429380, 5150580, 429530, 5150730]
    spacing_m: 10
    soil: {class: GF}
    dem_error: {rmse_m: 0.30, corr_length_m: 5}
    members: 4
    observers: {file: tests/data/tiny_observers.csv}
    missions:
      across: {start: [429395, 5150595], goal: [429515, 5150715]}
    evaluation: {realizations: 30}
