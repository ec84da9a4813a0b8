# The CMU Graphics Lab Motion Capture Database (mocap.cs.cmu.edu) in its BVH conversion
# for MotionBuilder (B. Hahne, cgspeed, 2010 release; e.g. github.com/una-dinosauria/cmu-mocap).
# Joints: Hips, LowerBack, Spine, Spine1 (thorax), Neck, Neck1, Head, LeftShoulder (clavicle),
# LeftArm (shoulder joint), LeftForeArm (elbow), LeftHand (wrist), LeftFingerBase (hand), ...
#
# units: CMU's skeleton unit, 1/0.45 inch = 0.056444 m (the ASF files' "length 0.45"; CMU FAQ).
#   Checked on the skeletons: subject 143's shoulder-to-wrist is 8.44 units = 0.48 m.
# axes: the file is Y up and its T-pose (frame 0) faces +Z, so its x is the subject's left.
#   Session (METHOD §1 body frame): x right = -x, y forward = z, z up = y.
# rotation_deg: the rest pose (all channels 0) holds the arms out sideways (T-pose); the
#   project's limb frames hang down along -z at zero angles (hal/teleop/body_frame.py), so
#   the arm objects are turned by 90 deg about y (left arm: -z to -x, right arm: -z to +x).
version: 1
source: bvh
units: cmu
axes: {x: -x, y: z, z: y}
objects:
  body:           {segment: Spine1}
  shoulder_left:  {segment: LeftArm, rotation_deg: [0, 90, 0]}
  elbow_left:     {segment: LeftForeArm, orientation: LeftArm, rotation_deg: [0, 90, 0]}
  wrist_left:     {segment: LeftHand, orientation: LeftFingerBase, rotation_deg: [0, 90, 0]}
  shoulder_right: {segment: RightArm, rotation_deg: [0, -90, 0]}
  elbow_right:    {segment: RightForeArm, orientation: RightArm, rotation_deg: [0, -90, 0]}
  wrist_right:    {segment: RightHand, orientation: RightFingerBase, rotation_deg: [0, -90, 0]}
