# Interbotix WidowX-250 6DOF ("wx250s"), Trossen Robotics: 6 DOF + gripper, nine Dynamixel X servos.
# This is armd's default arm.
#
# Where the numbers come from:
# - Link offsets, axes and joint limits: Interbotix/interbotix_ros_manipulators,
#   interbotix_xsarm_descriptions/urdf/wx250s.urdf.xacro. Waist 72 mm above the base plate;
#   shoulder 38.65 mm higher; elbow (0.04975, 0, 0.25) from the shoulder; forearm_roll 0.175,
#   wrist_angle 0.075, wrist_rotate 0.065 m further out along x; the tool is that xacro's
#   ee_gripper_link, 0.043 + 0.023 + 0.027575 = 0.093575 m beyond wrist_rotate, between the
#   fingers. Limits: shoulder -108..114 deg, elbow -123..92 deg, wrist_angle -100..123 deg; the
#   rolls are ±(π - 1e-5) there, written ±179.9 deg here so that the servo's goal stays inside
#   its 0..4095 tick range.
# - Servo ids, shadows and mounting: interbotix_xsarm_control/config/wx250s.yaml. Shoulder id 2
#   with shadow 3, elbow id 4 with shadow 5, the shadows mounted reversed (Drive_Mode 1,
#   Secondary_ID 2 and 4); wrist_angle (id 7) is also mounted reversed (Drive_Mode 1). armd keeps
#   that sign in `direction` instead of the servo's Drive_Mode register. Its tick limits agree
#   with the URDF limits above (e.g. shoulder 819..3345 = -108..114 deg).
# - Servo models: XM430-W350 from the waist to wrist_angle, XL430-W250 on wrist_rotate and the
#   gripper. The servo table of the 5-DOF wx250 (TrossenRobotics/interbotix_xsarms_docs,
#   servos_wx250.csv) splits them so; of the joints the 6-DOF adds, forearm_roll and wrist_angle
#   have current sensing in Interbotix's gravity-compensation config (motor_specs_wx250s.yaml),
#   which the XL430 lacks. Check the labels on your servos; `armd scan` will tell.
# - Speed: the URDF's π rad/s for every joint, which is the Velocity_Limit 131 (× 0.229 rpm =
#   30 rpm) that Interbotix writes to every servo. Acceleration (armd's choice): full speed in
#   0.5 s at waist/shoulder/elbow (6.28 rad/s²), in 0.3 s at the light wrist joints (10.5 rad/s²).
# - Poses: "sleep" is Interbotix's sleep_positions; "home" is their all-zero pose (upper arm up,
#   forearm level). The rest pose leans the forearm down and bends the wrist by 45 deg, so that
#   the two roll axes are not aligned (that is a wrist singularity) and the elbow is bent.
# - Gripper: the fingers travel 0.015..0.037 m each from the centre (URDF finger limits), a
#   0.030..0.074 m gap; the horn angles for those ends (-0.378 and 1.268 rad) follow from the crank
#   of horn_radius 0.014 m and arm_length 0.024 m in the control config. The angle-to-width map
#   is linear between them, an approximation of that crank.
# - Comfort ranges (armd's choice; the IK prefers them, the service moves outside them only when
#   asked): the pitch joints keep about a tenth of their range (rounded to 5 deg) away from each
#   hard stop, where the arm is folded against itself or stretched past the horizontal; the
#   forearm roll stays within a quarter turn (beyond it the wrist is upside down, and the same
#   point is reached with the forearm untwisted). The waist and the wrist rotate keep their
#   whole range: any bearing and any gripper roll are natural.

name: wx250s
base:
  name: base_link
  origin: {xyz: [0, 0, 0]}
  collision:
    - {type: box, center: [0, 0, 0.033], size: [0.10, 0.10, 0.066]}

joints:
  - name: waist
    type: revolute
    origin: {xyz: [0.0, 0.0, 0.072]}
    axis: [0, 0, 1]
    limits: {lower: -179.9deg, upper: 179.9deg, velocity: 3.14159, acceleration: 6.28}
    servo: {id: 1, model: XM430-W350}
    collision:
      - {type: capsule, from: [0, -0.03, 0.02], to: [0, 0.03, 0.02], radius: 0.02}
  - name: shoulder
    type: revolute
    origin: {xyz: [0.0, 0.0, 0.03865]}
    axis: [0, 1, 0]
    limits: {lower: -108deg, upper: 114deg, velocity: 3.14159, acceleration: 6.28}
    comfort: {lower: -85deg, upper: 90deg}
    servo: {id: 2, model: XM430-W350}
    shadows: [{id: 3, direction: -1}]
    collision:
      - {type: capsule, from: [0, 0, 0.03], to: [0.04975, 0, 0.25], radius: 0.03}
  - name: elbow
    type: revolute
    origin: {xyz: [0.04975, 0.0, 0.25]}
    axis: [0, 1, 0]
    limits: {lower: -123deg, upper: 92deg, velocity: 3.14159, acceleration: 6.28}
    comfort: {lower: -100deg, upper: 70deg}
    servo: {id: 4, model: XM430-W350}
    shadows: [{id: 5, direction: -1}]
    collision:
      - {type: capsule, from: [0.03, 0, 0], to: [0.175, 0, 0], radius: 0.028}
  - name: forearm_roll
    type: revolute
    origin: {xyz: [0.175, 0.0, 0.0]}
    axis: [1, 0, 0]
    limits: {lower: -179.9deg, upper: 179.9deg, velocity: 3.14159, acceleration: 10.5}
    comfort: {lower: -90deg, upper: 90deg}
    servo: {id: 6, model: XM430-W350}
    collision:
      - {type: capsule, from: [0, 0, 0], to: [0.05, 0, 0], radius: 0.025}
  - name: wrist_angle
    type: revolute
    origin: {xyz: [0.075, 0.0, 0.0]}
    axis: [0, 1, 0]
    limits: {lower: -100deg, upper: 123deg, velocity: 3.14159, acceleration: 10.5}
    comfort: {lower: -80deg, upper: 100deg}
    servo: {id: 7, model: XM430-W350, direction: -1}
    collision:
      - {type: capsule, from: [0.02, 0, 0], to: [0.065, 0, 0], radius: 0.025}
  - name: wrist_rotate
    type: revolute
    origin: {xyz: [0.065, 0.0, 0.0]}
    axis: [1, 0, 0]
    limits: {lower: -179.9deg, upper: 179.9deg, velocity: 3.14159, acceleration: 10.5}
    servo: {id: 8, model: XL430-W250}
    collision:
      - {type: capsule, from: [0.02, 0, 0], to: [0.055, 0, 0], radius: 0.028}

# The gripper points along the last link's x axis.
tool: {name: ee_gripper_link, origin: {xyz: [0.093575, 0.0, 0.0]}, approach: [1, 0, 0]}

rest: {waist: 0, shoulder: -20deg, elbow: 30deg, forearm_roll: 0, wrist_angle: 45deg, wrist_rotate: 0}

poses:
  home: {waist: 0, shoulder: 0, elbow: 0, forearm_roll: 0, wrist_angle: 0, wrist_rotate: 0}
  sleep: {waist: 0, shoulder: -1.80, elbow: 1.55, forearm_roll: 0, wrist_angle: 0.8, wrist_rotate: 0}

gripper:
  servo: {id: 9, model: XL430-W250}
  open: {angle: 1.268, width: 0.074}
  closed: {angle: -0.378, width: 0.030}
  collision:
    - {type: capsule, from: [-0.02, -0.026, 0], to: [-0.02, 0.026, 0], radius: 0.024}

# Interbotix sets every servo to Baud_Rate 3 (1 Mbps); their U2D2 appears as /dev/ttyDXL with
# their udev rule, as /dev/ttyUSB0 without it.
bus: {port: /dev/ttyUSB0, baudrate: 1000000, protocol: 2.0}

# Collision geometry (armd's estimate, review it against your arm): conservative capsules around each
# link's published offsets above, sized from the XM430/XL430 body (28.5 x 46.5 x 34 mm, ROBOTIS
# e-Manual; horn axis 11.25 mm below the servo's top) and the brackets around them; the base is a box
# to the height of the waist servo's top, the gripper a capsule across the fingers at their widest (74 mm).
# Interbotix publishes no primitive collision shapes (their URDF collides with the visual meshes).
# The forearm_roll link lies on the upper arm in the sleep pose, where the elbow's 92 deg limit (not
# the geometry) keeps them apart: that pair is allowed. `armd check` lists the others' contact rates.
collision:
  margin: 0.005
  allow: [[shoulder, forearm_roll]]
