# The place world (issue 14): a table, a bottle standing on it, a coaster beside it where
# the bottle is to be set down. Nothing is in the left gripper (no object is `in:` it): the
# left arm holds still at its start, its gripper at (0.78, 0.08, 0.05), 25 cm above the
# table; the coaster's range keeps the right arm's carry and retreat clear of it (the
# coaster nearest the middle, y = -0.09, still leaves the right forearm 1 cm or more).
# Poses in the robot base frame (m).
#
#   --set scene.objects.coaster.xy=[0.72,-0.19]               # where the coaster lies
#   --set scene.objects.coaster.range.position=[0.1,0.1]      # +- m drawn with --seed
#
# With these ranges the bottle (y -0.49..-0.39) and the coaster (y -0.29..-0.09) are
# always at least 10 cm apart in y, more than their radii (3.5 + 5 cm): no draw overlaps.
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
    xy: [0.75, -0.44]
    graspable: true
    mass: 0.45
    color: [0.20, 0.55, 0.25, 0.8]
    range: {position: [0.05, 0.05]}   # the grasp_bottle demonstrations: (0.75, -0.40) +- 5 cm
  coaster:
    shape: cylinder
    radius: 0.05
    height: 0.005                     # top face at z = -0.195
    on: table
    xy: [0.72, -0.19]
    color: [0.60, 0.20, 0.15, 1.0]
    range: {position: [0.10, 0.10]}   # +- 10 cm in x, y, drawn with --seed
# The bottle is set down on the coaster: their contact is no collision (the operator's
# hand, and a learned motion within its 5 mm tolerance, may press it a few mm into it).
allowed_contacts:
  - [bottle, coaster]
