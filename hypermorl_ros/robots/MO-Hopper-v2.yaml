# MO-Hopper-v2, the PGMORL benchmark's hopper (paper §4.1).  gymnasium's model with PGMORL's
# edits: joint damping 40, the leg joints unlimited, control ranges +-2/+-2/+-4 and gears
# 200/200/300; frame skip 5 (gym's hopper uses 4).
name: MO-Hopper-v2
description: a planar one-legged hopper
model:
  mjcf: gymnasium:hopper.xml
  edits:
    - {joints: actuated, set: {damping: 40.0, limited: false, range: [0, 0]}}
    - {actuator: thigh_joint, set: {ctrlrange: [-2, 2], gear: 200}}
    - {actuator: leg_joint, set: {ctrlrange: [-2, 2], gear: 200}}
    - {actuator: foot_joint, set: {ctrlrange: [-4, 4], gear: 300}}
    - {geom: floor, set: {size: [80, 80, 80]}}
control:
  frame_skip: 5          # 0.01 s a control step
  clip_action: true
episode:
  max_steps: 500
observation:
  - qpos: {exclude_root: [x]}
  - qvel: {clip: 10}
termination:
  healthy:
    - {joint: rootz, min: 0.4}
    - {joint: rooty, min: -90, max: 90, degrees: true}
    - {joint: thigh_joint, min: -90, max: 90, degrees: true}
    - {joint: leg_joint, min: -90, max: 90, degrees: true}
    - {joint: foot_joint, min: -90, max: 90, degrees: true}
objectives:              # speed against jump height, both with a small energy term
  speed:
    - {term: velocity, joint: rootx, scale: 1.5}
    - {term: control_energy, scale: -2.0e-4, offset: 1.0}
  jump height:
    - {term: position, joint: rootz, relative: true, scale: 12.0}
    - {term: control_energy, scale: -2.0e-4, offset: 1.0}
