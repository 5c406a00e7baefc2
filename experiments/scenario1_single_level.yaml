# Scenario 1 of Kanoun et al. (T-RO 2011) with reaching and gaze sharing one level: the top
# window of Fig. 6. Everything else is scenario1_prioritized.yaml (see the placement notes
# there). Because both tasks weigh the same, the robot settles in a trade-off as the head
# closes on the upper bar: neither task is completed (the reach ends 6.2 cm short, the gaze
# 1.5 degrees off, measured with the direct backend).
name: scenario1_single_level
description: reaching and gaze in one level behind bars, permanent constraints, CoM held
robot: hrp2_standin
initial_posture: half_sitting
dt: 0.01        # [s]
steps: 2000     # 20 s
solver: {backend: cvxpy, min_norm: true}   # the design's formulation; --backend direct is about 1.2x faster, same outcome
output: {dir: runs}

obstacles:
  - {name: upper_bar, shape: capsule, position: [0.22, 0.0, 1.10], rpy: [1.5707963267948966, 0, 0], radius: 0.02, length: 1.5}
  - {name: lower_bar, shape: capsule, position: [0.22, 0.0, 0.80], rpy: [1.5707963267948966, 0, 0], radius: 0.02, length: 1.5}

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
  - {type: com, name: com, mode: point, gain: 0.5}              # the ground projection, held

levels:
  - name: reaching and gaze
    rho: 0.1
    tasks:
      - {type: position, name: reaching, frame: r_hand, target: [0.82, -0.05, 1.01], gain: 0.5, max_speed: 0.2}
      - {type: gaze, name: gaze, target: [0.82, -0.05, 1.01], gain: 0.5, max_rate: 0.3}

can: {}
