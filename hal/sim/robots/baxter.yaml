# Rethink Robotics' Baxter: two 7-DoF arms, each with the electric parallel gripper.
# Read by hal/sim/robot_description.py; registered as robot.type sim_baxter
# (hal/sim/sim_baxter.py). Field reference: docs/hal.md, "Adding a robot".
name: baxter
description: Rethink Baxter, two 7-DoF arms with electric parallel grippers
model:
  urdf: baxter_description/urdf/baxter.urdf
  srdf: baxter_description/srdf/baxter_manipulation.srdf
base: {position: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
arms:                       # in the order of the configuration vector
  left:
    joints: [left_s0, left_s1, left_e0, left_e1, left_w0, left_w1, left_w2]
    # gripper in front of the robot, pointing forward (its z along base x, its x along
    # base y), frame at about (0.78, 0.08, 0.05) m: holds a glass upright
    home: [-0.422, 0.189, -0.731, 1.942, -2.738, 1.807, -0.683]
    gripper:
      frame: left_gripper
      finger_joints: [l_gripper_l_finger_joint, l_gripper_r_finger_joint]
      max_width: 0.09       # m, the wide finger slots
      speed: 0.09           # m/s: a full stroke in about a second
      radial_tolerance: 0.025
    teleop:                 # the operator's left hand (both modes, METHOD §3-4)
      hand: left
      shoulder: left_s1        # the wrist is scaled about s1 (zero configuration)
      workspace: [[0.30, 1.10], [-0.30, 1.00], [-0.15, 0.60]]   # x, y, z, m
      joint_mapping: true
  right:
    joints: [right_s0, right_s1, right_e0, right_e1, right_w0, right_w1, right_w2]
    # gripper 0.2 m above the table, pointing forward, ready to grasp a bottle from
    # above (gripper frame at about (0.62, -0.45, 0.12) m)
    home: [-0.513, -0.224, 0.319, 2.39, 2.028, 1.517, -0.65]
    gripper:
      frame: right_gripper
      finger_joints: [r_gripper_l_finger_joint, r_gripper_r_finger_joint]
      max_width: 0.09
      speed: 0.09
      radial_tolerance: 0.025
    teleop:                 # the operator's right hand (both modes, METHOD §3-4)
      hand: right
      shoulder: right_s1       # the wrist is scaled about s1 (zero configuration)
      workspace: [[0.30, 1.10], [-1.00, 0.30], [-0.15, 0.60]]   # x, y, z, m
      joint_mapping: true
control:
  modes: [position, raw_position, velocity]   # Baxter's SDK joint modes
  velocity_timeout: 0.2     # s, as Baxter's motor controller
  position_speed: 0.3       # the SDK's default joint position speed ratio
collision:
  check: true
  static_joints: [head_pan]  # never commanded: the head counts as static, like the torso
