# Scenario 2 of Kanoun, Lamiroux & Wieber (T-RO 2011), Section VI-C (Fig. 8, Fig. 9): an
# attractor field pulls the right hand to an object (level 1), the gaze keeps looking at it
# (level 2), and an inequality keeps the hand out of the vision field, a cylinder of radius
# 0.14 m around the optical axis (level 3). Permanent constraints as in scenario 1 without the
# bars: joint limits, 21 self-collision pairs, feet, and the CoM's ground projection held
# where it starts (an equality, as the paper states).
#
# Choices:
# - the object is 0.45 m ahead, 0.10 m to the right, at 0.85 m, reachable with the CoM held;
#   once the gaze is on it, the object lies on the optical axis, so the last centimetres of
#   the reach are inside the field. The level-3 inequality holds until it conflicts with the
#   attractor; then the hand enters the field (8.7 s) while level 1 converges to the object
#   (the paper's outcome). The ablations in variants/ show where the entry comes from: without
#   the gaze (scenario2_no_gaze) or without the attractor (scenario2_no_attractor) the hand
#   never enters the field;
# - attractor: K = 2e-2 and lambda_1 P_a bounded in [2.5e-5, 1e-3] m^2/s, lambda_1 = 0.5 1/s,
#   as in the paper. The row is eq. 54 with its sign fixed and with the factor K of dP_a/dt:
#   that is 1/K = 50 times the printed feedback (a declared deviation, see the README). It is
#   written normalised (normalize: true, the hand's speed towards the object, at most
#   max_speed 0.2 m/s), so that rho = 0.1 as on the other levels does not stall it: the hand
#   ends within 0.01 mm of the object. The row K (p_h - p_t)^T J_h vanishes at the object; with
#   rho = 0.1 it stalled 4 cm short, and the earlier workaround, rho = 0.002, still ended 3.5 cm
#   short;
# - vision field: r = 0.14 m, eps = 5e-5 m/s, lambda_3 = 0.5 1/s, as in the paper; field
#   length 2 m (the paper gives none);
# - rho = 0.1 (rho^2 = 0.01, the paper's order) on every level;
# - the gaze feedback bound is 0.05 m^2/s, for the reason given in scenario1_prioritized.yaml.
name: scenario2
description: attractor (level 1), gaze (level 2), hand out of the vision field (level 3), CoM held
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
  - {type: com, name: com, mode: point, gain: 0.5}              # the ground projection, held

levels:
  - name: attractor
    rho: 0.1
    tasks:
      - {type: attractor, name: attractor, frame: r_hand, target: [0.45, -0.10, 0.85], gain: 0.5,
         stiffness: 0.02, lower: 2.5e-5, upper: 1.0e-3, normalize: true, max_speed: 0.2}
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
