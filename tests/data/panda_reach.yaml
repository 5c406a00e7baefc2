# Any URDF works: the Franka Panda from pybullet_data (fixed base, no description file), a
# position task on a link under joint-limit ODIs.
name: panda_reach
robot: panda
initial_posture: {base: neutral, joints: {panda_joint2: -0.3, panda_joint4: -2.0, panda_joint6: 1.8}}
dt: 0.01
steps: 400
constraints:
  - {type: joint_limits, gain: 0.5}
levels:
  - name: reach
    rho: 0.01
    tasks:
      - {type: position, name: reach, frame: panda_hand, target: [0.45, 0.25, 0.45], gain: 2.0, max_speed: 0.3}
  - name: posture
    rho: 0.01
    tasks:
      - {type: posture, gain: 0.5, reference: neutral, joints: [panda_joint1, panda_joint3, panda_joint5]}
