# MO-Walker2d-v2, the PGMORL benchmark's walker (paper §4.1): speed against energy efficiency.
# gymnasium's v5 model with PGMORL's edits: joint damping 3, geom density 1500, and the right
# foot's friction 0.9 (gymnasium's v5 gives both feet 1.9).
name: MO-Walker2d-v2
description: a planar biped
model:
  mjcf: gymnasium:walker2d_v5.xml
  edits:
    - {joints: actuated, set: {damping: 3.0}}
    - {geoms: all, set: {density: 1500}}
    - {geom: foot_geom, set: {friction: 0.9}}
control:
  frame_skip: 4          # 0.008 s a control step
  clip_action: true
episode:
  max_steps: 500
observation:
  - qpos: {exclude_root: [x]}
  - qvel: {clip: 10}
objectives:
  speed:
    - {term: velocity, joint: rootx}
    - {term: alive, value: 1.0}
  energy efficiency:
    - {term: control_energy, scale: -1.0, offset: 4.0}
    - {term: alive, value: 1.0}
termination:
  healthy:
    - {joint: rootz, min: 0.8, max: 2.0}
    - {joint: rooty, min: -1.0, max: 1.0}
