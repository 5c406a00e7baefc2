# How Scenario 2's outcome depends on the vision field's epsilon and gain (lambda_3): a 4 x 4
# grid, 16 runs of 30 s.
#
#   hqpbench sweep sweep_scenario2           (docs/studies.md: what it finds, how long it took)
#
# held: the time until the hand enters the vision field (its residual first exceeds 1e-4 m);
# reach: the attractor's potential at the end; shaky: the total variation of qdot [rad/s].
name: sweep_scenario2
description: Scenario 2, vision-field epsilon x gain
experiment: scenario2.yaml
set: {solver.backend: direct}
parameters:
  levels[2].tasks[0].epsilon: {range: [1.0e-5, 1.0e-3], log: true, num: 4}   # [m/s]
  levels[2].tasks[0].gain: {values: [0.125, 0.25, 0.5, 1.0]}                 # lambda_3 [1/s]
sample: grid
metrics:
  held: {series: tasks, column: vision field, reduce: time_to, above: 1.0e-4, never: end}
  reach: {series: tasks, column: attractor, reduce: final}
  shaky: {series: qdot, column: all, reduce: total_variation}
output: {dir: sweeps}
