# Scenario 1 (scenario1_prioritized.yaml, 6 s of it) with hardware in the loop through lagging
# drives: every joint follows its command with a 50 ms first-order lag after 2 cycles (20 ms) of
# dead time, and every step starts from where the joints are. The free-flyer, which no drive
# measures, is the controller's own integration: while the legs lag behind it, the feet drift.
# Run it with --can --with-joint-sim; hqpbench plot RUN_IDEAL RUN_LAG draws both runs.
name: hil_scenario1_lag
description: Scenario 1 in a closed loop through lagging drives (50 ms lag, 2 cycles dead time)
robot: hrp2_standin
initial_posture: half_sitting
dt: 0.01        # [s]
steps: 600      # 6 s: the reach and the feet's drift
solver: {backend: direct, min_norm: true}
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
  - name: reaching
    rho: 0.1
    tasks:
      - {type: position, name: reaching, frame: r_hand, target: [0.82, -0.05, 1.01], gain: 0.5, max_speed: 0.2}
  - name: gaze
    rho: 0.1
    tasks:
      - {type: gaze, name: gaze, target: [0.82, -0.05, 1.01], gain: 0.5, max_rate: 0.3}

can:
  closed_loop: true
  interface: virtual   # with --with-joint-sim: the joints answer in this process
  speed: null          # as fast as the loop goes
  drive_model: {time_constant: 0.05, dead_time: 2}   # [s], [cycles]: every joint
