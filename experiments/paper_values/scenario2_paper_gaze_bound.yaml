# The paper's value where hqpbench differs: experiments/scenario2.yaml with the gaze feedback
# bounded by 4e-4 m^2/s (Sec. VI-B) instead of 0.05. The gaze is not acquired in 30 s, the
# object never lies in the vision field, and the hand reaches it without entering the field.
name: scenario2_paper_gaze_bound
description: "scenario2 with the paper's gaze feedback bound, 4e-4 m^2/s"
robot: hrp2_standin
initial_posture: half_sitting
dt: 0.01        # [s]
steps: 3000     # 30 s
solver: {backend: cvxpy, min_norm: true}   # the design's formulation; --backend direct is about 1.2x faster, same outcome
output: {dir: runs}

constraints:
  - {type: joint_limits, gain: 0.5}
  - {type: collision, gain: 0.5, d_min: 0.01, self_pairs: true}
  - {type: pose, name: right foot, frame: r_sole, gain: 0.5}
  - {type: pose, name: left foot, frame: l_sole, gain: 0.5}
  - {type: com, name: com, mode: point, gain: 0.5}              # the ground projection, held

levels:
  - name: attractor
    rho: 0.1
    tasks:
      - {type: attractor, name: attractor, frame: r_hand, target: [0.45, -0.10, 0.85], gain: 0.5,
         stiffness: 0.02, lower: 2.5e-5, upper: 1.0e-3, normalize: true, max_speed: 0.2}
  - name: gaze
    rho: 0.1
    tasks:
      - {type: gaze, name: gaze, target: [0.45, -0.10, 0.85], gain: 0.5, max_rate: 4.0e-4}
  - name: vision field
    rho: 0.1
    tasks:
      - {type: vision_field, name: vision field, frame: r_hand, radius: 0.14, epsilon: 5.0e-5, gain: 0.5,
         length: 2.0}

can: {}
