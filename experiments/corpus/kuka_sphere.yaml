# A KUKA iiwa (fixed base, 7 joints) reaching past a sphere, for the stack corpus of
# `hqpbench bench corpus`: joint limits and collision dampers, a position task, a posture task.
name: kuka_sphere
robot: kuka_iiwa
initial_posture: {base: neutral, joints: {lbr_iiwa_joint_2: 0.6, lbr_iiwa_joint_4: -1.2, lbr_iiwa_joint_6: 0.8}}
dt: 0.01
steps: 300
obstacles:
  - {name: ball, shape: sphere, position: [0.5, 0.1, 0.55], radius: 0.05}
constraints:
  - {type: joint_limits, gain: 0.5}
  - {type: collision, gain: 2, d_min: 0.02, obstacle_links: [lbr_iiwa_link_5, lbr_iiwa_link_6, lbr_iiwa_link_7]}
levels:
  - name: reach
    tasks:
      - {type: position, name: reach, frame: lbr_iiwa_link_7, target: [0.55, -0.15, 0.45], gain: 2, max_speed: 0.4}
  - name: posture
    tasks:
      - {type: posture, name: posture, gain: 0.5, reference: neutral}
