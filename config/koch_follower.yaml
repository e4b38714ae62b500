# Koch v1.1 follower arm (Jess Moss's revision of Alexander Koch's low-cost arm, built by LeRobot users):
# 5 DOF + gripper, two XL430-W250 and four XL330-M288 on one bus. Its leader is koch_leader.yaml.
#
# Where the numbers come from:
# - Servo models and ids: jess-moss/koch-v1-1 README (follower bill of materials: 2x XL430-W250-T,
#   4x XL330-M288-T; every servo set to 1 Mbps, ids 1 at the shoulder to 6 at the gripper) and the
#   LeRobot Koch docs (huggingface.co/docs/lerobot/koch): shoulder_pan 1 and shoulder_lift 2 are the
#   XL430-W250, elbow_flex 3, wrist_flex 4, wrist_roll 5 and the gripper 6 the XL330-M288. The joint
#   names are LeRobot's.
# - Link offsets: the URDF of the original arm, which v1.1 keeps ("small changes": screw holes,
#   a leader platform): AlexanderKoch-Koch/low_cost_robot, ros2_ws/src/low_cost_robot_description/
#   urdf/low_cost_robot.urdf. Its joint origins, turned by -90 deg about z so the arm reaches along +x
#   here, rounded to 0.1 mm: pan axis 39 mm above the base, lift 17.3 mm higher, elbow
#   (14.8, 0, 108.3) mm from the lift axis, wrist flex (90.5, 0, 2.7) mm from the elbow, wrist roll
#   45 mm below the wrist flex. In the zero pose the upper arm stands up, the forearm points
#   forward and the wrist points down.
# - REVIEW (armd's estimates, not published):
#   - the tool point, 80 mm beyond the wrist roll axis between the jaws (the URDF has no tool frame;
#     its moving jaw hinges 13 mm below the roll joint);
#   - the joint limits: the URDF's joints are "continuous"; these keep the links apart (elbow folded
#     at most 60 deg onto the upper arm) and the roll off the 0/4095 seam;
#   - the axes' signs (all pitch axes +y here) and the servo offsets (0): run `armd calibrate` on
#     your arm; it finds each servo's `direction` and `offset`;
#   - the gripper's angles and widths (a 0-70 mm opening over 0..1.2 rad of the jaw servo);
#   - the speeds: about half the no-load speed (XL430-W250 at 12 V: 61 rpm = 6.4 rad/s; XL330-M288 at
#     5 V: 103 rpm = 10.8 rad/s, ROBOTIS e-Manual), so 3 rad/s at the XL430 joints and 4 rad/s at the
#     XL330 ones; full speed in 0.3 s.

name: koch_follower
base:
  name: base_link
  origin: {xyz: [0, 0, 0]}
  collision:
    - {type: box, center: [0, 0, 0.0125], size: [0.07, 0.07, 0.025]}

joints:
  - name: shoulder_pan
    type: revolute
    origin: {xyz: [0.0, 0.0, 0.039]}
    axis: [0, 0, 1]
    limits: {lower: -110deg, upper: 110deg, velocity: 3.0, acceleration: 10.0}
    servo: {id: 1, model: XL430-W250, offset: 0deg, direction: 1}
    collision:
      - {type: capsule, from: [0, 0, -0.01], to: [0, 0, 0.012], radius: 0.024}
  - name: shoulder_lift
    type: revolute
    origin: {xyz: [0.0, 0.0, 0.0173]}
    axis: [0, 1, 0]
    limits: {lower: -90deg, upper: 90deg, velocity: 3.0, acceleration: 10.0}
    servo: {id: 2, model: XL430-W250, offset: 0deg, direction: 1}
    collision:
      - {type: capsule, from: [0, 0, 0.025], to: [0.0148, 0, 0.085], radius: 0.016}
  - name: elbow_flex
    type: revolute
    origin: {xyz: [0.0148, 0.0, 0.1083]}
    axis: [0, 1, 0]
    limits: {lower: -90deg, upper: 60deg, velocity: 4.0, acceleration: 13.0}
    servo: {id: 3, model: XL330-M288, offset: 0deg, direction: 1}
    collision:
      - {type: capsule, from: [0.02, 0, 0], to: [0.075, 0, 0.002], radius: 0.013}
  - name: wrist_flex
    type: revolute
    origin: {xyz: [0.0905, 0.0, 0.0027]}
    axis: [0, 1, 0]
    limits: {lower: -100deg, upper: 100deg, velocity: 4.0, acceleration: 13.0}
    servo: {id: 4, model: XL330-M288, offset: 0deg, direction: 1}
    collision:
      - {type: capsule, from: [0, 0, -0.015], to: [0, 0, -0.03], radius: 0.013}
  - name: wrist_roll
    type: revolute
    origin: {xyz: [0.0, 0.0, -0.045]}
    axis: [0, 0, -1]
    limits: {lower: -170deg, upper: 170deg, velocity: 4.0, acceleration: 13.0}
    servo: {id: 5, model: XL330-M288, offset: 0deg, direction: 1}
    collision:
      - {type: capsule, from: [0, 0, -0.015], to: [0, 0, -0.045], radius: 0.014}

# The jaws point along the last link's -z axis (down in the zero pose).
tool: {name: gripper_tip, origin: {xyz: [0.0, 0.0, -0.08]}, approach: [0, 0, -1]}

rest: {shoulder_pan: 0, shoulder_lift: 0, elbow_flex: 0, wrist_flex: 0, wrist_roll: 0}

poses:
  zero: {shoulder_pan: 0, shoulder_lift: 0, elbow_flex: 0, wrist_flex: 0, wrist_roll: 0}
  reach_forward: {shoulder_pan: 0, shoulder_lift: 20deg, elbow_flex: -20deg, wrist_flex: 0, wrist_roll: 0}

gripper:
  servo: {id: 6, model: XL330-M288, offset: 0deg, direction: 1}
  open: {angle: 1.2, width: 0.07}
  closed: {angle: 0.0, width: 0.0}
  collision:
    - {type: box, center: [0, 0, 0.02], size: [0.03, 0.04, 0.03]}

# Both Koch boards (Waveshare serial bus servo driver) show up as ttyACM devices on Linux; the
# follower's is often the second one plugged in. `armd find-port` tells which is which.
bus: {port: /dev/ttyACM0, baudrate: 1000000, protocol: 2.0}

# Collision geometry (armd's estimate, review it against your arm): capsules along the link offsets
# above, 13-16 mm in radius from the XL330 body (20 x 34 x 26 mm, ROBOTIS e-Manual) and the printed
# links around it; 24 mm at the pan joint's XL430 (28.5 x 46.5 x 34 mm); the base as a 25 mm plate.
# The URDF collides with its visual meshes, so no primitives are published.
collision:
  margin: 0.004
