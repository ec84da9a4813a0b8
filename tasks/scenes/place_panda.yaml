# The place world on the Panda (issue 14, tasks/place_panda.yaml): a Franka Panda
# (robot.type sim_panda) on a table top, a bottle standing in reach on its right, a
# coaster on its left where the bottle is to be set down. The bottle fits the Franka
# Hand (6 cm across; the fingers open to 8 cm) and is grasped from above, 7 cm above its
# centre (3 cm below its top). Poses in the robot base frame (m): x forward, z up, the
# table top at z = 0 (the Panda's base stands on it).
#
#   --set scene.objects.coaster.xy=[0.50,0.15]                # where the coaster lies
#   --set scene.objects.coaster.range.position=[0.1,0.1]      # +- m drawn with --seed
#
# With these ranges the bottle (y -0.25..-0.15) and the coaster (y 0.05..0.25) are always
# at least 20 cm apart in y, more than their radii (3 + 5 cm): no draw overlaps.
objects:
  table:
    shape: box
    size: [0.90, 1.20, 0.04]
    position: [0.30, 0.0, -0.02]      # top face at z = 0
    color: [0.55, 0.42, 0.30, 1.0]
  bottle:
    shape: cylinder
    radius: 0.03
    height: 0.20
    on: table
    xy: [0.45, -0.20]
    graspable: true
    mass: 0.4
    color: [0.20, 0.55, 0.25, 0.8]
    range: {position: [0.05, 0.05]}   # the panda_grasp_bottle demonstrations' range
  coaster:
    shape: cylinder
    radius: 0.05
    height: 0.005                     # top face at z = 0.005
    on: table
    xy: [0.50, 0.15]
    color: [0.60, 0.20, 0.15, 1.0]
    range: {position: [0.10, 0.10]}   # +- 10 cm in x, y, drawn with --seed
# The bottle is set down on the coaster: their contact is no collision.
allowed_contacts:
  - [bottle, coaster]
