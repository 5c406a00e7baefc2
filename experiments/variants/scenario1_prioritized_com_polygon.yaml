# Variant of experiments/scenario1_prioritized.yaml: the CoM projection kept inside the support polygon with a
# 2 cm margin (an inequality) instead of held where it starts (the paper's equality). hqpbench
# shipped this relaxation until the CoM was held as the paper says; it is kept because it
# teaches how much the outcome depends on it: the robot may lean out over its feet, and the
# scenario was placed for that (with the CoM held, this placement's reach stalls 9.6 cm short).
#
# Scenario 1 of Kanoun, Lamiroux & Wieber (T-RO 2011), Section VI-B, prioritized (Fig. 5, Fig. 6
# bottom, Fig. 7): reach for an object behind horizontal bars (level 1), keep looking at it
# (gaze, level 2), under permanent constraints: 56 joint limits, 33 collision pairs (21 self
# pairs + 6 links x 2 bars), both feet held in place, CoM projection inside the support polygon.
#
# Placement (hrp2_standin in half-sitting, waist at x = 0, soles at z = 0):
# - the bars are 0.30 m in front of the waist, at 0.80 m and 1.15 m: the hand passes between
#   them; the upper bar is 0.20 m in front of and below the face, so the head reaches it once
#   the robot leans forward to reach;
# - the object is 0.95 m ahead, 0.20 m to the right, at 0.95 m: beyond the arm's reach from
#   the standing posture (shoulder-to-object 0.96 m, arm 0.62 m), so the trunk must lean, and
#   the head, pitched down to look at the object, meets the upper bar. Reaching still
#   converges; the gaze error then grows (the paper's outcome);
# - gains 0.5 1/s everywhere, rho^2 = 0.01 (rho = 0.1) for both task levels, as in the paper;
#   the reaching feedback is bounded by 0.2 m/s as in the paper.
# - the gaze feedback bound: the paper's 4e-4 m^2/s is for its unstated length of ov and time
#   scale; with ov = 1 m it would turn the head at 4e-4 rad/s, and the gaze would never be
#   acquired in 20 s. 0.05 m^2/s (about 0.08 rad/s here) lets the gaze converge before the head
#   meets the bar. Try --set levels[1].tasks[0].max_rate=4e-4 to see the paper's number.
name: scenario1_prioritized_com_polygon
description: reaching behind bars (level 1), gaze (level 2), permanent constraints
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
  - name: reaching
    rho: 0.1
    tasks:
      - {type: position, name: reaching, frame: r_hand, target: [0.95, -0.20, 0.95], gain: 0.5, max_speed: 0.2}
  - name: gaze
    rho: 0.1
    tasks:
      - {type: gaze, name: gaze, target: [0.95, -0.20, 0.95], gain: 0.5, max_rate: 0.05}

can: {}
