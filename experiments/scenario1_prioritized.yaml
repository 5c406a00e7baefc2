# Scenario 1 of Kanoun, Lamiroux & Wieber (T-RO 2011), Section VI-B, prioritized (Fig. 5, Fig. 6
# bottom, Fig. 7): reach for an object behind horizontal bars (level 1), keep looking at it
# (gaze, level 2), under permanent constraints: 56 joint limits, 33 collision pairs (21 self
# pairs + 6 links x 2 bars), both feet held in place, and the projection of the centre of mass
# on the ground held where it starts (an equality, as the paper states).
#
# Placement (hrp2_standin in half-sitting, waist at x = 0, soles at z = 0). With the CoM held,
# the robot cannot lean out over its feet: it reaches by bending the knees and the trunk, so
# the head goes down (from 1.31 m to about 1.0 m) and then forward. Each choice, measured with
# the direct backend:
# - the object is 0.82 m ahead, 0.05 m to the right, at 1.01 m: within reach with the CoM held
#   (the reach ends 6 mm from it; 0.95 m ahead, the old placement, stalls 9.6 cm short), and
#   nearly straight ahead and level with the lowered head, so that the neck's joint limits
#   leave the gaze free (0.20 m to the right, the head's pan limit ended the gaze at 6 degrees
#   even without any bar);
# - the bars are 0.22 m in front of the waist, at 0.80 m and 1.10 m: the hand passes between
#   them; the upper bar lies where the head goes once the trunk bends to finish the reach,
#   16 cm from the head when the gaze is acquired (within 1 degree from 6.4 s, 0.77 degree at
#   7.5 s), then the head closes on it and is held at d_min = 1 cm while the gaze error grows to
#   16 degrees at 20 s. With the upper bar out of the way (variants/scenario1_no_upper_bar.yaml)
#   the gaze ends 1.8 degrees off: the bar, not a joint limit, makes it deviate;
# - gains 0.5 1/s everywhere, rho^2 = 0.01 (rho = 0.1) for both task levels, as in the paper;
#   the reaching feedback is bounded by 0.2 m/s as in the paper;
# - the gaze feedback bound: the paper's 4e-4 m^2/s is for its unstated length of ov and time
#   scale; with ov = 1 m it would turn the head at 4e-4 rad/s, and the gaze would never be
#   acquired in 20 s (experiments/paper_values/ shows it). 0.3 m^2/s (about 0.4 rad/s here)
#   lets it be acquired before the head meets the bar.
name: scenario1_prioritized
description: reaching behind bars (level 1), gaze (level 2), permanent constraints, CoM held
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
  - name: reaching
    rho: 0.1
    tasks:
      - {type: position, name: reaching, frame: r_hand, target: [0.82, -0.05, 1.01], gain: 0.5, max_speed: 0.2}
  - name: gaze
    rho: 0.1
    tasks:
      - {type: gaze, name: gaze, target: [0.82, -0.05, 1.01], gain: 0.5, max_rate: 0.3}

can: {}
