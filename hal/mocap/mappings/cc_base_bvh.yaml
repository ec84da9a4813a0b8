# BVH exported from Reallusion iClone / Character Creator on the "CC_Base" skeleton, in cm
# (e.g. the CMU database retargeted in github.com/DragonForgedTheArtist/IClone-CMU-Mocap).
# Joints: CC_Base_Hip, CC_Base_Waist, CC_Base_Spine01, CC_Base_Spine02 (thorax),
# CC_Base_L_Clavicle, CC_Base_L_Upperarm (shoulder joint), CC_Base_L_Forearm (elbow),
# CC_Base_L_Hand (wrist), ...
#
# units: cm (hip height about 105, shoulder-to-wrist 50.9).
# axes: Y up; the thorax's rest frame has x to the subject's left and z forward.
#   Session (METHOD §1 body frame): x right = -x, y forward = z, z up = y.
# rotation_deg: every arm bone points along its joint's +y at rest (the arms up); the
#   project's limb frames hang down along -z (hal/teleop/body_frame.py): a half turn about y.
version: 1
source: bvh
units: cm
axes: {x: -x, y: z, z: y}
objects:
  body:           {segment: CC_Base_Spine02}
  shoulder_left:  {segment: CC_Base_L_Upperarm, rotation_deg: [0, 180, 0]}
  elbow_left:     {segment: CC_Base_L_Forearm, orientation: CC_Base_L_Upperarm, rotation_deg: [0, 180, 0]}
  wrist_left:     {segment: CC_Base_L_Hand, rotation_deg: [0, 180, 0]}
  shoulder_right: {segment: CC_Base_R_Upperarm, rotation_deg: [0, 180, 0]}
  elbow_right:    {segment: CC_Base_R_Forearm, orientation: CC_Base_R_Upperarm, rotation_deg: [0, 180, 0]}
  wrist_right:    {segment: CC_Base_R_Hand, rotation_deg: [0, 180, 0]}
