# Koch v1.1 leader arm: the arm a person moves by hand to drive koch_follower.yaml (`armd follow`).
# Six XL330-M077 on one bus, read with torque off; its trigger drives the follower's gripper.
#
# Where the numbers come from:
# - Servo models and ids: jess-moss/koch-v1-1 README (leader bill of materials: 6x XL330-M077-T, the
#   77.5:1 XL330, easy to turn by hand; every servo at 1 Mbps, ids 1 at the shoulder to 6 at the
#   gripper trigger) and the LeRobot Koch docs (huggingface.co/docs/lerobot/koch): shoulder_pan 1,
#   shoulder_lift 2, elbow_flex 3, wrist_flex 4, wrist_roll 5, gripper 6, all XL330-M077. The joint
#   names are LeRobot's and the follower's: `armd follow` pairs joints by name.
# - Link offsets: REVIEW (armd's estimate). No kinematic model of the leader is published (the repository
#   holds CAD files only); it is built as a replica of the follower whose joint angles carry over one
#   to one, so it takes the follower's offsets (the original arm's URDF, see koch_follower.yaml). They
#   only matter to `armd fk` on the leader and to the simulated leader's load; following uses angles.
# - Joint limits: REVIEW (armd's estimate). The hand may take the leader anywhere its printed parts
#   allow; these are wider than the follower's, whose own limits clamp what it is asked.
# - Trigger: REVIEW (armd's estimate): 0 rad at rest (jaws open on the follower), 0.8 rad pulled
#   (closed). LeRobot holds the trigger open with a little current; armd leaves it limp.
# - Offsets and directions: 0 and 1 until `armd calibrate` finds them on your arm.

name: koch_leader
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
    limits: {lower: -150deg, upper: 150deg, velocity: 4.0, acceleration: 13.0}
    servo: {id: 1, model: XL330-M077, offset: 0deg, direction: 1}
    collision:
      - {type: capsule, from: [0, 0, -0.01], to: [0, 0, 0.012], radius: 0.024}
  - name: shoulder_lift
    type: revolute
    origin: {xyz: [0.0, 0.0, 0.0173]}
    axis: [0, 1, 0]
    limits: {lower: -100deg, upper: 100deg, velocity: 4.0, acceleration: 13.0}
    servo: {id: 2, model: XL330-M077, offset: 0deg, direction: 1}
    collision:
      - {type: capsule, from: [0, 0, 0.025], to: [0.0148, 0, 0.085], radius: 0.016}
  - name: elbow_flex
    type: revolute
    origin: {xyz: [0.0148, 0.0, 0.1083]}
    axis: [0, 1, 0]
    limits: {lower: -100deg, upper: 70deg, velocity: 4.0, acceleration: 13.0}
    servo: {id: 3, model: XL330-M077, offset: 0deg, direction: 1}
    collision:
      - {type: capsule, from: [0.02, 0, 0], to: [0.075, 0, 0.002], radius: 0.013}
  - name: wrist_flex
    type: revolute
    origin: {xyz: [0.0905, 0.0, 0.0027]}
    axis: [0, 1, 0]
    limits: {lower: -110deg, upper: 110deg, velocity: 4.0, acceleration: 13.0}
    servo: {id: 4, model: XL330-M077, offset: 0deg, direction: 1}
    collision:
      - {type: capsule, from: [0, 0, -0.015], to: [0, 0, -0.03], radius: 0.013}
  - name: wrist_roll
    type: revolute
    origin: {xyz: [0.0, 0.0, -0.045]}
    axis: [0, 0, -1]
    limits: {lower: -170deg, upper: 170deg, velocity: 4.0, acceleration: 13.0}
    servo: {id: 5, model: XL330-M077, offset: 0deg, direction: 1}
    collision:
      - {type: capsule, from: [0, 0, -0.015], to: [0, 0, -0.045], radius: 0.014}

# The jaws point along the last link's -z axis (down in the zero pose).
tool: {name: gripper_tip, origin: {xyz: [0.0, 0.0, -0.08]}, approach: [0, 0, -1]}

rest: {shoulder_pan: 0, shoulder_lift: 0, elbow_flex: 0, wrist_flex: 0, wrist_roll: 0}

poses:
  zero: {shoulder_pan: 0, shoulder_lift: 0, elbow_flex: 0, wrist_flex: 0, wrist_roll: 0}
  reach_forward: {shoulder_pan: 0, shoulder_lift: 20deg, elbow_flex: -20deg, wrist_flex: 0, wrist_roll: 0}

gripper:
  servo: {id: 6, model: XL330-M077, offset: 0deg, direction: 1}
  open: {angle: 0.0, width: 0.07}
  closed: {angle: 0.8, width: 0.0}
  collision:
    - {type: box, center: [0, 0, 0.02], size: [0.03, 0.04, 0.03]}

# The leader's board is often the first ttyACM device plugged in; `armd find-port` tells which is which.
bus: {port: /dev/ttyACM1, baudrate: 1000000, protocol: 2.0}

# Collision geometry: the follower's (armd's estimate, see koch_follower.yaml); a leader is never
# commanded, so it only shows in `armd check`.
collision:
  margin: 0.004
