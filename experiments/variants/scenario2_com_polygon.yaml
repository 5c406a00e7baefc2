# Variant of experiments/scenario2.yaml: the CoM projection kept inside the support polygon with a
# 2 cm margin (an inequality) instead of held where it starts (the paper's equality). hqpbench
# shipped this relaxation until the CoM was held as the paper says; it is kept because it
# teaches how much the outcome depends on it: the robot may lean out over its feet, and the
# scenario was placed for that (with the CoM held, this placement's reach stalls 9.6 cm short).
#
# Scenario 2 of Kanoun, Lamiroux & Wieber (T-RO 2011), Section VI-C (Fig. 8, Fig. 9): an
# attractor field pulls the right hand to an object (level 1), the gaze keeps looking at it
# (level 2), and an inequality keeps the hand out of the vision field, a cylinder of radius
# 0.14 m around the optical axis (level 3). Permanent constraints as in scenario 1 without
# the bars: joint limits, 21 self-collision pairs, feet, CoM.
#
# Choices:
# - the object is 0.45 m ahead, 0.10 m to the right, at 0.85 m, reachable without leaning;
#   once the gaze is on it, the object lies on the optical axis, so the last centimetres of
#   the reach are inside the field: the level-3 inequality holds until it conflicts with the
#   attractor, then the hand enters the field while level 1 keeps converging (the paper's
#   outcome);
# - attractor: K = 2e-2 and lambda_1 P_a bounded in [2.5e-5, 1e-3] m^2/s, lambda_1 = 0.5 1/s,
#   as in the paper; vision field: r = 0.14 m, eps = 5e-5 m/s, lambda_3 = 0.5 1/s, as in the
#   paper; field length 2 m;
# - rho: 0.1 (rho^2 = 0.01, the paper's order) for levels 2 and 3. For level 1 the attractor
#   row K (p_h - p_t)^T J_h is about 0.01 times a position row, and with rho = 0.1 it moved
#   the hand at 1.4 % of the demanded rate (P_a from 3.5e-3 to 3.4e-3 in 19 s, measured); rho
#   is scaled with the row, to 0.002, so that the attractor converges in the run's 30 s.
# - the gaze feedback bound is 0.05 m^2/s for the reason given in scenario1_prioritized.yaml.
name: scenario2_com_polygon
description: attractor (level 1), gaze (level 2), hand out of the vision field (level 3)
robot: hrp2_standin
initial_posture: half_sitting
dt: 0.01        # [s]
steps: 3000     # 30 s
solver: {backend: cvxpy, min_norm: true}   # the design's formulation; --backend direct is about 1.2x faster, same outcome
output: {dir: runs}

constraints:
  - {type: joint_limits, gain: 0.5}
  - {type: collision, gain: 0.5, d_min: 0.01, self_pairs: true}
  - {type: pose, name: right foot, frame: r_sole, gain: 0.5}
  - {type: pose, name: left foot, frame: l_sole, gain: 0.5}
  - {type: com, name: com, mode: polygon, margin: 0.02, gain: 0.5}

levels:
  - name: attractor
    rho: 0.002
    tasks:
      - {type: attractor, name: attractor, frame: r_hand, target: [0.45, -0.10, 0.85], gain: 0.5,
         stiffness: 0.02, lower: 2.5e-5, upper: 1.0e-3}
  - name: gaze
    rho: 0.1
    tasks:
      - {type: gaze, name: gaze, target: [0.45, -0.10, 0.85], gain: 0.5, max_rate: 0.05}
  - name: vision field
    rho: 0.1
    tasks:
      - {type: vision_field, name: vision field, frame: r_hand, radius: 0.14, epsilon: 5.0e-5, gain: 0.5,
         length: 2.0}

can: {}
