# The paper's eq. 54 as printed (with its sign fixed): <p_h - p_t | J_h> qdot = -clip(lambda_1 P_a),
# without the factor K of dP_a/dt. That is hqpbench's attractor with lambda_1 and both bounds
# multiplied by K = 2e-2 (0.5 -> 0.01 1/s, [2.5e-5, 1e-3] -> [5e-7, 2e-5] m^2/s), written so
# here, and with the exact (not normalised) row and rho = 0.1 as the paper's other levels: the
# hand crawls towards the object (hqpbench paper measures how far it gets in 30 s).
name: scenario2_paper_eq54
description: "scenario2 with eq. 54 as printed (sign fixed): feedback K times hqpbench's"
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
      - {type: attractor, name: attractor, frame: r_hand, target: [0.45, -0.10, 0.85], gain: 0.01,
         stiffness: 0.02, lower: 5.0e-7, upper: 2.0e-5}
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
