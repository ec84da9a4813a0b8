# The CMU Graphics Lab Motion Capture Database (mocap.cs.cmu.edu) in its BVH conversion
# for 3ds Max (B. Hahne, cgspeed, 2009 release; e.g. github.com/yuki-koyama/bvh11 resources).
# Joints: Hips, lowerback, Chest, Chest2 (thorax), lowerneck, Neck, Head, LeftCollar
# (clavicle), LeftShoulder (shoulder joint), LeftElbow (elbow), LeftWrist (wrist),
# lhand (hand), ...
#
# units: CMU's skeleton unit, 1/0.45 inch = 0.056444 m (the ASF files' "length 0.45"; CMU
#   FAQ). Checked: this release's own metre-scaled copy divides by exactly 0.056444.
# axes: Y up, the subject faces +Z at rest (its x is the subject's left).
#   Session (METHOD §1 body frame): x right = -x, y forward = z, z up = y.
# The rest pose (all channels 0) has the arms hanging down: the project's limb frames
# (hal/teleop/body_frame.py) without a turn.
version: 1
source: bvh
units: cmu
axes: {x: -x, y: z, z: y}
objects:
  body:           {segment: Chest2}
  shoulder_left:  {segment: LeftShoulder}
  elbow_left:     {segment: LeftElbow, orientation: LeftShoulder}
  wrist_left:     {segment: LeftWrist, orientation: lhand}
  shoulder_right: {segment: RightShoulder}
  elbow_right:    {segment: RightElbow, orientation: RightShoulder}
  wrist_right:    {segment: RightWrist, orientation: rhand}
