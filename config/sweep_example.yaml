# An example sweep for terrain-soil-sweep (README, "Sweeps on Ray"): the figure-eight demo
# drive on the Stryker / CL soil parameters, cohesion x saturation, 2 x 3 = 6 cases.
#   terrain-soil-sweep config/sweep_example.yaml --out sweep_out --workers 2
# Paths are relative to this file.
scenario: figure_eight
params: stryker_cl.yaml
# The first 20 s of the drive on a 10 cm grid keep the example to about a minute.
duration_s: 20.0
set:
  grid.resolution_m: 0.1
grid:
  soil.cohesion_kpa: [15.0, 27.4]
  soil.saturation_pct: [30.0, 50.0, 70.0]
keep: summary
