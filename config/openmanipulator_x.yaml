# ROBOTIS OpenMANIPULATOR-X (RM-X52-TNM): 4 DOF + gripper, five XM430-W350-T on one TTL bus.
#
# Where the numbers come from:
# - Link offsets and servo ids: ROBOTIS-GIT/open_manipulator, open_manipulator_libs
#   (OpenManipulator::initOpenManipulator): joint1 at (0.012, 0, 0.017) from the base, then
#   (0, 0, 0.0595), (0.024, 0, 0.128), (0.124, 0, 0) and the tool at (0.126, 0, 0); ids 11-14,
#   gripper 15. The same offsets are in open_manipulator_description's URDF (whose ROS 2 version
#   puts its base frame 17 mm higher, at joint1's height). Joint2's axis is thus 76.5 mm above
#   the base, the "77" of the e-Manual's dimension drawing.
# - Joint limits: the ROS 2 open_manipulator_x URDF (open_manipulator_description): joint1 ±π,
#   joint2 ±1.5, joint3 -1.5..1.4, joint4 -1.7..1.97 rad. (open_manipulator_libs allows a bit
#   more: joint2 -2.05..π/2, joint3 -π/2..1.53, joint4 -1.8..2.0; the URDF's are the tighter.)
# - Speed: the URDF's 4.8 rad/s is the XM430-W350's no-load speed at 12 V (46 rpm, e-Manual);
#   loaded servos are slower, so armd plans with 3.0 rad/s (about 65 % of it) and 8 rad/s²
#   (full speed in under 0.4 s); lower them for heavy payloads.
# - Rest and named poses: the ROBOTIS teleop/GUI "home pose" (0, -1.05, 0.35, 0.70) rad, elbow
#   bent and wrist down; "init" is their all-zero pose (upper arm up, forearm level).
# - Gripper: open_manipulator_libs drives the fingers ±0.010 m with -0.015 m/rad, so open is
#   -0.667 rad and closed +0.667 rad; the widths are the e-Manual's 20-75 mm stroke, mapped
#   linearly between those angles (an approximation).
# - Comfort ranges (armd's choice; the IK prefers them, the service moves outside them only when
#   asked): joints 2-4 keep a tenth of their range (rounded to 0.05 rad) away from each hard stop,
#   where the arm is folded against itself or stretched flat; joint1 keeps its whole range.

name: openmanipulator_x
base:
  name: world
  origin: {xyz: [0, 0, 0]}
  collision:
    - {type: box, center: [0.012, 0, 0.0085], size: [0.06, 0.06, 0.017]}

joints:
  - name: joint1
    type: revolute
    origin: {xyz: [0.012, 0.0, 0.017]}
    axis: [0, 0, 1]
    limits: {lower: -180deg, upper: 180deg, velocity: 3.0, acceleration: 8.0}
    servo: {id: 11, model: XM430-W350}
    collision:
      - {type: capsule, from: [0, 0, 0.015], to: [0, 0, 0.0595], radius: 0.021}
  - name: joint2
    type: revolute
    origin: {xyz: [0.0, 0.0, 0.0595]}
    axis: [0, 1, 0]
    limits: {lower: -1.5, upper: 1.5, velocity: 3.0, acceleration: 8.0}
    comfort: {lower: -1.2, upper: 1.2}
    servo: {id: 12, model: XM430-W350}
    collision:
      - {type: capsule, from: [0, 0, 0.02], to: [0.024, 0, 0.128], radius: 0.02}
  - name: joint3
    type: revolute
    origin: {xyz: [0.024, 0.0, 0.128]}
    axis: [0, 1, 0]
    limits: {lower: -1.5, upper: 1.4, velocity: 3.0, acceleration: 8.0}
    comfort: {lower: -1.2, upper: 1.1}
    servo: {id: 13, model: XM430-W350}
    collision:
      - {type: capsule, from: [0.02, 0, 0], to: [0.124, 0, 0], radius: 0.02}
  - name: joint4
    type: revolute
    origin: {xyz: [0.124, 0.0, 0.0]}
    axis: [0, 1, 0]
    limits: {lower: -1.7, upper: 1.97, velocity: 3.0, acceleration: 8.0}
    comfort: {lower: -1.35, upper: 1.6}
    servo: {id: 14, model: XM430-W350}
    collision:
      - {type: capsule, from: [0.02, 0, 0], to: [0.075, 0, 0], radius: 0.021}

# The gripper points along the last link's x axis.
tool: {name: end_effector_link, origin: {xyz: [0.126, 0.0, 0.0]}, approach: [1, 0, 0]}

rest: {joint1: 0.0, joint2: -1.05, joint3: 0.35, joint4: 0.70}

poses:
  home: {joint1: 0.0, joint2: -1.05, joint3: 0.35, joint4: 0.70}
  init: {joint1: 0.0, joint2: 0.0, joint3: 0.0, joint4: 0.0}

gripper:
  servo: {id: 15, model: XM430-W350}
  open: {angle: -0.667, width: 0.075}
  closed: {angle: 0.667, width: 0.020}
  collision:
    - {type: box, center: [-0.02, 0, 0], size: [0.05, 0.08, 0.02]}

# ROBOTIS ships the OpenMANIPULATOR-X servos at 1 Mbps (the ROS 2 description's default is 115200).
bus: {port: /dev/ttyUSB0, baudrate: 1000000, protocol: 2.0}

# Collision geometry (armd's estimate, review it against your arm): capsules around the link offsets
# above, 20-21 mm in radius from the XM430-W350 body (28.5 x 46.5 x 34 mm, ROBOTIS e-Manual) that each
# link carries; the base plate as a 17 mm box up to joint1; the gripper a box over the fingers at
# the 75 mm stroke. The ROBOTIS URDF collides with its visual meshes, so no primitives are published.
collision:
  margin: 0.005
