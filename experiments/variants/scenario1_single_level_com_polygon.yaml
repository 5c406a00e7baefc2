# Variant of experiments/scenario1_single_level.yaml: the CoM projection kept inside the support polygon with a
# 2 cm margin (an inequality) instead of held where it starts (the paper's equality). hqpbench
# shipped this relaxation until the CoM was held as the paper says; it is kept because it
# teaches how much the outcome depends on it: the robot may lean out over its feet, and the
# scenario was placed for that (with the CoM held, this placement's reach stalls 9.6 cm short).
#
# Scenario 1 of Kanoun et al. (T-RO 2011) with reaching and gaze sharing one level: the top
# window of Fig. 6. Everything else is scenario1_prioritized.yaml (see the placement notes
# there). The head is stopped by the upper bar before the hand reaches, and because both tasks
# weigh the same, the robot settles in a trade-off: neither task is completed.
name: scenario1_single_level_com_polygon
description: reaching and gaze in one level behind bars, permanent constraints
robot: hrp2_standin
initial_posture: half_sitting
dt: 0.01        # [s]
steps: 2000     # 20 s
solver: {backend: cvxpy, min_norm: true}   # the design's formulation; --backend direct is about 1.2x faster, same outcome
output: {dir: runs}

obstacles:
  - {name: upper_bar, shape: capsule, position: [0.30, 0.0, 1.15], rpy: [1.5707963267948966, 0, 0], radius: 0.02, length: 1.5}
  - {name: lower_bar, shape: capsule, position: [0.30, 0.0, 0.80], rpy: [1.5707963267948966, 0, 0], radius: 0.02, length: 1.5}

constraints:
  - {type: joint_limits, gain: 0.5}
  - type: collision
    gain: 0.5
    d_min: 0.01          # [m]
    self_pairs: true     # the 21 pairs of the robot description
    obstacle_links: [HEAD_LINK1_capsule, CHEST_LINK1_capsule, RARM_LINK2_capsule, RARM_LINK3_capsule,
                     RARM_LINK5_capsule, LARM_LINK5_capsule]
  - {type: pose, name: right foot, frame: r_sole, gain: 0.5}   # held at its initial pose
  - {type: pose, name: left foot, frame: l_sole, gain: 0.5}
  - {type: com, name: com, mode: polygon, margin: 0.02, gain: 0.5}

levels:
  - name: reaching and gaze
    rho: 0.1
    tasks:
      - {type: position, name: reaching, frame: r_hand, target: [0.95, -0.20, 0.95], gain: 0.5, max_speed: 0.2}
      - {type: gaze, name: gaze, target: [0.95, -0.20, 0.95], gain: 0.5, max_rate: 0.05}

can: {}
