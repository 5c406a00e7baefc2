# A robot hqpbench does not model by hand: the xArm6 of pybullet_data, its description written
# by `hqpbench describe` (robots/xarm6/xarm6.yaml). The gripper flange reaches a point on the
# far side of a bar while its orientation is held, under joint limits, self-collision and a
# bar it must not touch. See docs/robots.md.
name: xarm6_reach
description: xArm6 reaching past a bar, orientation held, self-collision pairs from describe
robot: xarm6
initial_posture: {base: neutral, joints: {joint3: -1.0, joint5: 1.0}}
dt: 0.01        # [s]
steps: 600      # 6 s
solver: {backend: direct}

obstacles:
  - {name: bar, shape: capsule, position: [0.40, 0.0, 0.22], rpy: [1.5707963267948966, 0, 0], radius: 0.02, length: 0.6}

constraints:
  - {type: joint_limits, gain: 0.5, margin: 0.05}
  - type: collision
    gain: 0.5
    d_min: 0.01
    self_pairs: true                      # the pairs `hqpbench describe` kept
    obstacle_links: [link4, link5, link6]

levels:
  - name: reach
    tasks:
      - {type: position, name: reaching, frame: link6, target: [0.30, 0.20, 0.10], gain: 1.0, max_speed: 0.2}
  - name: orientation
    tasks:
      - {type: orientation, name: flange orientation, frame: link6, gain: 1.0}   # held at the start
