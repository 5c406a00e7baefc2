# Starter description of xarm6_robot.urdf, written by `hqpbench describe` on 2026-12-20.
# Each key is documented in docs/robots.md of hqpbench. Check the collision pairs, then
# name the soles and the camera if your tasks need them.
name: xarm6_robot
urdf: 'pybullet_data:xarm/xarm6_robot.urdf'
base: fixed
# 6 joint coordinates = 6 columns of q

# One frame per link: the link's URDF frame (its joint frame, not its centre of mass).
# Add points on links with xyz (and rpy, URDF roll-pitch-yaw) in that frame.
frames:
  world: {link: world}
  link_base: {link: link_base}
  link1: {link: link1}
  link2: {link: link2}
  link3: {link: link3}
  link4: {link: link4}
  link5: {link: link5}
  link6: {link: link6}

# Support polygons for com tasks: vertices (x, y) [m] in a frame under each foot, e.g.
# a frame  r_sole: {link: right_foot, xyz: [0, 0, -0.05]}  and
# soles:
#   r_sole: [[0.10, 0.05], [-0.08, 0.05], [-0.08, -0.05], [0.10, -0.05]]

# The gaze point and optical axis (in the camera frame) for gaze and vision-field tasks:
# camera: {frame: head, axis: [1, 0, 0]}

# Self-collision pairs: 21 pairs of links with geometry, of which 6 adjacent, 5 never near;
# kept: the 10 that come within 0.01 m over 1000 configurations sampled within the
# limits (seed 0). The comment gives the closest distance seen [m].
collision_pairs:
  - [link_base, link3]   # -0.022
  - [link_base, link4]   # -0.073
  - [link_base, link5]   # -0.081
  - [link_base, link6]   # -0.054
  - [link1, link4]   # -0.065
  - [link1, link5]   # -0.058
  - [link1, link6]   # -0.058
  - [link2, link4]   # -0.007
  - [link2, link5]   # -0.030
  - [link2, link6]   # -0.039

# The reference configuration: joints not named are 0 (clipped into the limits).
half_sitting: {}
