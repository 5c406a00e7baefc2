# Ablation of experiments/scenario2.yaml (see its notes): the gaze level removed: the head never turns to the object, so the object stays out of the
# vision field and the attractor never conflicts with it; the hand reaches the object without
# entering the field (tests/test_scenarios.py).
name: scenario2_no_gaze
description: 'ablation of scenario2: no gaze level'
robot: hrp2_standin
initial_posture: half_sitting
dt: 0.01
steps: 3000
solver:
  backend: cvxpy
  min_norm: true
output:
  dir: runs
constraints:
- type: joint_limits
  gain: 0.5
- type: collision
  gain: 0.5
  d_min: 0.01
  self_pairs: true
- type: pose
  name: right foot
  frame: r_sole
  gain: 0.5
- type: pose
  name: left foot
  frame: l_sole
  gain: 0.5
- type: com
  name: com
  mode: point
  gain: 0.5
levels:
- name: attractor
  rho: 0.1
  tasks:
  - type: attractor
    name: attractor
    frame: r_hand
    target:
    - 0.45
    - -0.1
    - 0.85
    gain: 0.5
    stiffness: 0.02
    lower: 2.5e-05
    upper: 0.001
    normalize: true
    max_speed: 0.2
- name: vision field
  rho: 0.1
  tasks:
  - type: vision_field
    name: vision field
    frame: r_hand
    radius: 0.14
    epsilon: 5.0e-05
    gain: 0.5
    length: 2.0
can: {}
