# The paper's own question (Section VI-C, end): tune the gains and regularisation of Scenario 2
# so that the last inequality task, the hand kept out of the vision field, holds as long as
# possible while the attractor above it still converges fully and without oscillation.
#
#   hqpbench tune tune_scenario2            (docs/studies.md: what it finds, how long it took)
#
# - held: the time until the vision-field residual first exceeds 1e-4 m (the hand enters the
#   field); maximised.
# - reach: the attractor's potential P_a at the end of the 30 s; "converged fully" is
#   P_a <= 1e-8 m^2 (with K = 0.02, the hand within 1 mm of the object).
# - shaky: the total variation of qdot, sum over steps of |qdot_k+1 - qdot_k| [rad/s]: how much
#   the command jumps (the study's total_variation of all qdot columns); the constraint allows
#   1.0.
# The first trial is the experiment's own (hand-tuned) values; the direct backend gives the same
# outcome as cvxpy here, a little faster.
name: tune_scenario2
description: Scenario 2 gains, rho and epsilon, tuned so that the vision field holds longest
experiment: scenario2.yaml
set: {solver.backend: direct}
parameters:
  levels[0].rho: {range: [0.01, 1.0], log: true}                   # attractor level
  levels[0].tasks[0].gain: {range: [0.1, 2.0], log: true}          # lambda_1
  levels[2].rho: {range: [0.01, 1.0], log: true}                   # vision-field level
  levels[2].tasks[0].gain: {range: [0.1, 2.0], log: true}          # lambda_3
  levels[2].tasks[0].epsilon: {range: [1.0e-5, 1.0e-3], log: true} # [m/s]
metrics:
  held: {series: tasks, column: vision field, reduce: time_to, above: 1.0e-4, never: end}
  reach: {series: tasks, column: attractor, reduce: final}
  shaky: {series: qdot, column: all, reduce: total_variation}
  step_ms: {run: step_ms}
objectives:
  - {metric: held, direction: maximize}
constraints:
  - {metric: reach, max: 1.0e-8}
  - {metric: shaky, max: 1.0}
trials: 60
batch: 2
seed: 0
output: {dir: tunes}
