# The stack a new user reported as "infeasible" (DAQP, then OSQP at its iteration limit): a
# Franka Panda reaching past a sphere, rho 0 everywhere, the fingers in no task of level 2
# (two zero eigenvalues in its Hessian). Used by `hqpbench bench corpus` (with rho, gains and
# d_min varied) and by tests/test_stack_corpus.py.
name: panda_sphere
robot: panda
initial_posture: {base: neutral, joints: {panda_joint1: 0.0, panda_joint2: -0.7853981633974483, panda_joint3: 0.0, panda_joint4: -2.356194490192345, panda_joint5: 0.0, panda_joint6: 1.5707963267948966, panda_joint7: 0.7853981633974483, panda_finger_joint1: 0.02, panda_finger_joint2: 0.02}}
dt: 0.01
steps: 300   # the collision gain 0.5 variant failed at step 140 before the fix
obstacles:
  - {name: ball, shape: sphere, position: [0.45, 0.0, 0.44], radius: 0.04}
constraints:
  - {type: joint_limits, gain: 0.5}
  - {type: collision, gain: 5, d_min: 0.02, obstacle_links: [panda_hand, panda_leftfinger, panda_rightfinger, panda_link5, panda_link6, panda_link7]}
levels:
  - name: reach
    tasks:
      - {type: position, name: reach, frame: panda_hand, target: [0.60, 0.0, 0.35], gain: 3, max_speed: 0.4}
  - name: posture
    tasks:
      - {type: posture, name: posture, gain: 1.0, joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]}
