# A 22-joint game-style skeleton (Mixamo-like; a namespace prefix such as ``mixamorig:`` is dropped
# before matching): Hips, Spine, Spine1, Spine2, Neck, Head, LeftShoulder, LeftArm, LeftForeArm,
# LeftHand, LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase and the Right... joints.
name: game22
detect:
  - [Hips, Spine, Spine1, Spine2, Neck, Head, LeftShoulder, LeftArm, LeftForeArm, LeftHand, LeftUpLeg,
     LeftLeg, LeftFoot, LeftToeBase]
mirror: [[Left, Right]]
points:
  pelvis: Hips
  spine_mid: Spine1
  thorax: Neck
  head: Head.end
  l_clavicle: LeftShoulder
  l_shoulder: LeftArm
  l_elbow: LeftForeArm
  l_wrist: LeftHand
  l_hand_end: LeftHand.end
  l_hip: LeftUpLeg
  l_knee: LeftLeg
  l_ankle: LeftFoot
  l_toe: LeftToeBase
  l_toe_end: LeftToeBase.end
frames:
  pelvis: Hips
  torso: Spine2
  head: Head
  l_clavicle: LeftShoulder
  l_upper_arm: LeftArm
  l_lower_arm: LeftForeArm
  l_hand: LeftHand
  l_thigh: LeftUpLeg
  l_shin: LeftLeg
  l_foot: LeftFoot
