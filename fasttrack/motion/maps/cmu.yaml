# The CMU database skeleton, as cgspeed BVH (Hips, LHipJoint, LeftUpLeg, ...) and as Acclaim ASF
# (root, lhipjoint, lfemur, ...). For each entry the first joint present in the file wins.
# CMU's anatomical wrist is the origin of lwrist (the end of lradius); its thorax marker (neck base)
# is the origin of lowerneck. ``X.end`` is joint X's end site (for ASF: the end of bone X).
name: cmu
detect:
  - [Hips, LHipJoint, LeftUpLeg, LowerBack, Neck1, LeftForeArm]
  - [root, lfemur, ltibia, lowerneck, lhumerus, lradius]
mirror: [[Left, Right], [LThumb, RThumb], [LHip, RHip], [l, r]]
points:
  pelvis: [Hips, root]
  spine_mid: [Spine, upperback]
  thorax: [Neck, lowerneck]
  head: [Head.end, head.end]
  l_clavicle: [LeftShoulder, lclavicle]
  l_shoulder: [LeftArm, lhumerus]
  l_elbow: [LeftForeArm, lradius]
  l_wrist: [LeftHand, lwrist]
  l_hand_end: [LeftHandIndex1.end, lfingers.end, LeftFingerBase, lhand]
  l_hip: [LeftUpLeg, lfemur]
  l_knee: [LeftLeg, ltibia]
  l_ankle: [LeftFoot, lfoot]
  l_toe: [LeftToeBase, ltoes]
  l_toe_end: [LeftToeBase.end, ltoes.end]
frames:
  pelvis: [Hips, root]
  torso: [Spine1, thorax]
  head: [Head, head]
  l_clavicle: [LeftShoulder, lclavicle]
  l_upper_arm: [LeftArm, lhumerus]
  l_lower_arm: [LeftHand, lwrist]        # the forearm twist lives in CMU's wrist bone
  l_hand: [LeftFingerBase, lhand, LeftHand]
  l_thigh: [LeftUpLeg, lfemur]
  l_shin: [LeftLeg, ltibia]
  l_foot: [LeftFoot, lfoot]
