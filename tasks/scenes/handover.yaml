# The handover world (issue 14): a table, a bottle standing on it before the right arm, a
# flat mat on the left arm's side where the left arm is to set the bottle down. Nothing is
# in either gripper at the start (no object is `in:` one). Poses in the robot base frame
# (m).
#
#   --set scene.objects.mat.xy=[0.68,0.30]                    # where the mat lies
#   --set scene.objects.mat.range.position=[0.05,0.05]        # +- m drawn with --seed
#
# The bottle's range is the grasp_bottle demonstrations' ((0.75, -0.40) +- 5 cm: the pour
# job's skill is reused as it is); the bottle (y -0.45..-0.35) and the mat
# (y 0.25..0.35) are 60 cm apart: no draw overlaps.
objects:
  table:
    shape: box
    size: [0.70, 1.40, 0.05]
    position: [0.80, 0.0, -0.225]     # top face at z = -0.20
    color: [0.55, 0.42, 0.30, 1.0]
  bottle:
    shape: cylinder
    radius: 0.035
    height: 0.22
    on: table
    xy: [0.75, -0.40]
    graspable: true
    mass: 0.45
    color: [0.20, 0.55, 0.25, 0.8]
    range: {position: [0.05, 0.05]}   # the grasp_bottle demonstrations' range
  mat:
    shape: box
    size: [0.12, 0.12, 0.005]         # top face at z = -0.195
    on: table
    xy: [0.68, 0.30]
    color: [0.25, 0.30, 0.60, 1.0]
    range: {position: [0.05, 0.05]}   # +- 5 cm in x, y, drawn with --seed
# The bottle is set down on the mat: their contact is no collision. Either hand may touch
# the bottle while the other one holds it: the left closes around it at the handover and
# carries it out of the open right fingers (a held object otherwise meets only its
# holders' hands).
allowed_contacts:
  - [bottle, mat]
  - [bottle, left_gripper]
  - [bottle, right_gripper]
