# The alternative the paper argues against (Sec. I), on Scenario 1: experiments/scenario1_prioritized.yaml
# with its collision inequalities replaced by a repulsive potential field written as an equality
# task at the top level (type: repulsion). Every pair closer than d_act = 2 cm gets the row
# grad_d qdot = 0.5 (d_act - d): its separation speed is prescribed, not bounded. Measured with
# the direct backend: the upper arm meets the lower bar at 1.7 s and is held there (2.0 cm), for
# the equality forbids it to move away as well as closer; the reach ends 16 cm short (HQP:
# 6 mm). With d_act = 3 cm a self pair of the legs starts inside the field, the top level has
# no exact solution, the feet slide 1.3 mm and the robot turns away (reach 1.45 m off). See
# tests/test_scenarios.py, and `hqpbench paper`, which draws the two runs side by side.
name: scenario1_potential_field
description: "the paper's foil: scenario1_prioritized with collision avoidance as a repulsive potential field (an equality)"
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
  - type: repulsion     # instead of the collision inequality: pushes every pair closer than d_act apart
    gain: 0.5
    d_act: 0.02          # [m] the field's reach: 2 cm, 1 cm beyond the inequality's d_min
    self_pairs: true     # the 21 pairs of the robot description
    obstacle_links: [HEAD_LINK1_capsule, CHEST_LINK1_capsule, RARM_LINK2_capsule, RARM_LINK3_capsule,
                     RARM_LINK5_capsule, LARM_LINK5_capsule]
  - {type: pose, name: right foot, frame: r_sole, gain: 0.5}   # held at its initial pose
  - {type: pose, name: left foot, frame: l_sole, gain: 0.5}
  - {type: com, name: com, mode: point, gain: 0.5}              # the ground projection, held

levels:
  - name: reaching
    rho: 0.1
    tasks:
      - {type: position, name: reaching, frame: r_hand, target: [0.82, -0.05, 1.01], gain: 0.5, max_speed: 0.2}
  - name: gaze
    rho: 0.1
    tasks:
      - {type: gaze, name: gaze, target: [0.82, -0.05, 1.01], gain: 0.5, max_rate: 0.3}

can: {}
