# MO-Swimmer-v2, the PGMORL benchmark's swimmer (paper §4.1): forward speed against energy
# efficiency.  The model is gymnasium's swimmer with PGMORL's edits (gear 300, joint names
# as in PGMORL's own XML); every constant is the benchmark's.
name: MO-Swimmer-v2
description: a three-link swimmer in a viscous fluid
model:
  mjcf: gymnasium:swimmer.xml
  edits:
    - {joint: free_body_rot, rename: rot}
    - {joint: motor1_rot, rename: rot2}
    - {joint: motor2_rot, rename: rot3}
    - {actuators: all, set: {gear: 300}}
control:
  frame_skip: 4          # 0.04 s a control step
  clip_action: true
episode:
  max_steps: 500
observation:
  - qpos: {exclude_root: [x, y]}
  - qvel
objectives:
  speed:
    - {term: velocity, joint: slider1}
  energy efficiency:
    - {term: control_energy, scale: -0.15, offset: 0.3}
