# positioner_sim/sim: the simulated stage (plant eq. 1-8 + sensors). Shared by the
# `positioner` runner (both topologies) and launch/sim_graph.launch.py. SI units.
# The runner overrides clock_mode / seed / duration_s per run (positioner run --clock/--seed).
# Every parameter: positioner_sim/parameters.py (docs/parameters.md).
sim:
  ros__parameters:
    clock_mode: lockstep      # lockstep (advance on each answered sample, publish /clock) | realtime
    rate_hz: 1000.0           # sample / control rate [Hz]
    seed: 0                   # sensor-noise random seed [1]
