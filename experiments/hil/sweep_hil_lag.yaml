# Where do the constraints stop holding when the drives lag? Scenario 1 closed through emulated
# drives (hil_scenario1_lag.yaml) over a grid of first-order lag x dead time: 24 runs of 3 s,
# each starting every step from where the emulated joints answered.
#
#   hqpbench sweep sweep_hil_lag          (loop: closed runs each variant through its can: profile,
#                                          the joints emulated in the worker on a virtual bus of its own)
#
# margin: the collision task's least room (min over the run of d - d_min) [m]; feet and com:
# their worst residual [m]; tracking: |measured - commanded| over the joints (row norm), its
# mean over the run [rad]; reach: the hand's distance to the target at the end [m].
name: sweep_hil_lag
description: Scenario 1 closed through lagging drives, lag x dead time
experiment: hil_scenario1_lag.yaml
loop: closed
set: {steps: 300}
parameters:
  can.drive_model.time_constant: {values: [0.0, 0.005, 0.01, 0.02, 0.05, 0.1]}   # [s]
  can.drive_model.dead_time: {values: [0, 1, 2, 4]}                       # [cycles of 10 ms]
sample: grid
metrics:
  margin: {series: margins, column: collision, reduce: min}
  feet: {series: tasks, column: right foot, reduce: max}
  com: {series: tasks, column: com, reduce: max}
  tracking: {series: tracking, column: all, reduce: mean}
  reach: {series: tasks, column: reaching, reduce: final}
  completed: {run: completed}
output: {dir: sweeps}
