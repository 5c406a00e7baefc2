# Description of the HRP-2-class kinematic stand-in (not HRP-2): what the URDF does not say.
# Every estimate and its reason: README.md beside this file.
name: hrp2_standin
urdf: hrp2_standin.urdf
base: floating   # the loader adds a world root link and six virtual joints

frames:
  waist:   {link: BODY}  # free-flyer frame, at hip height
  chest:   {link: CHEST_LINK1}
  r_sole:  {link: RLEG_LINK5, xyz: [0, 0, -0.105]}  # ankle-to-sole offset (public)
  l_sole:  {link: LLEG_LINK5, xyz: [0, 0, -0.105]}
  r_wrist: {link: RARM_LINK5, xyz: [0, 0, -0.087]}  # wrist force sensor (public)
  l_wrist: {link: LARM_LINK5, xyz: [0, 0, -0.087]}
  r_hand:  {link: RARM_LINK5, xyz: [0, 0, -0.12]}  # hand centre, the reaching point
  l_hand:  {link: LARM_LINK5, xyz: [0, 0, -0.12]}
  head:    {link: HEAD_LINK1, xyz: [0.02, 0, 0.17]}  # head centre (capsule centre)
  camera:  {link: HEAD_LINK1, xyz: [0.10, 0, 0.17]}  # camera point o, optical axis +x

# support polygons in the sole frames, (x forward, y left) [m]: front 0.130, back 0.100,
# inner 0.056, outer 0.075 from the ankle (public)
soles:
  r_sole: [[0.130, 0.056], [-0.100, 0.056], [-0.100, -0.075], [0.130, -0.075]]
  l_sole: [[0.130, 0.075], [-0.100, 0.075], [-0.100, -0.056], [0.130, -0.056]]

camera: {frame: camera, axis: [1, 0, 0]}

# Self-collision pairs worth checking: hands and forearms against the trunk, the head, the
# thighs and each other, and the two legs against each other. Pairs joined by one joint (or by
# joints with no geometry between them, e.g. upper arm and chest) are left out: their capsules
# touch by construction.
collision_pairs:
  - [RARM_LINK5_capsule, CHEST_LINK1_capsule]
  - [RARM_LINK5_capsule, BODY_capsule]
  - [RARM_LINK5_capsule, HEAD_LINK1_capsule]
  - [RARM_LINK5_capsule, RLEG_LINK2_capsule]
  - [RARM_LINK5_capsule, LLEG_LINK2_capsule]
  - [RARM_LINK3_capsule, CHEST_LINK1_capsule]
  - [RARM_LINK3_capsule, BODY_capsule]
  - [RARM_LINK3_capsule, RLEG_LINK2_capsule]
  - [LARM_LINK5_capsule, CHEST_LINK1_capsule]
  - [LARM_LINK5_capsule, BODY_capsule]
  - [LARM_LINK5_capsule, HEAD_LINK1_capsule]
  - [LARM_LINK5_capsule, LLEG_LINK2_capsule]
  - [LARM_LINK5_capsule, RLEG_LINK2_capsule]
  - [LARM_LINK3_capsule, CHEST_LINK1_capsule]
  - [LARM_LINK3_capsule, BODY_capsule]
  - [LARM_LINK3_capsule, LLEG_LINK2_capsule]
  - [RARM_LINK5_capsule, LARM_LINK5_capsule]
  - [RARM_LINK3_capsule, LARM_LINK3_capsule]
  - [RLEG_LINK2_capsule, LLEG_LINK2_capsule]
  - [RLEG_LINK3_capsule, LLEG_LINK3_capsule]
  - [RLEG_LINK5_capsule, LLEG_LINK5_capsule]

# public half-sitting pose (sot-hrp2); joints not listed are 0
half_sitting:
  base_tz: 0.648702
  RLEG_JOINT2: -0.453786
  RLEG_JOINT3: 0.872665
  RLEG_JOINT4: -0.418879
  LLEG_JOINT2: -0.453786
  LLEG_JOINT3: 0.872665
  LLEG_JOINT4: -0.418879
  RARM_JOINT0: 0.261799
  RARM_JOINT1: -0.17453
  RARM_JOINT3: -0.523599
  LARM_JOINT0: 0.261799
  LARM_JOINT1: 0.17453
  LARM_JOINT3: -0.523599
