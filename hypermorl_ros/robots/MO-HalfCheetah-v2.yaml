# MO-HalfCheetah-v2, the PGMORL benchmark's half cheetah (paper §4.1): speed (capped at 4)
# against energy efficiency.  gymnasium's model with a larger floor; PGMORL's episodes end when
# the torso pitches beyond 50 degrees (gym's never end).
name: MO-HalfCheetah-v2
description: a planar two-legged runner
model:
  mjcf: gymnasium:half_cheetah.xml
  total_mass: 14         # the file's settotalmass, applied after compiling
  edits:
    - {geom: floor, set: {size: [80, 80, 80]}}
control:
  frame_skip: 5          # 0.05 s a control step
  clip_action: true
episode:
  max_steps: 500
observation:
  - qpos: {exclude_root: [x]}
  - qvel
objectives:
  speed:
    - {term: velocity, joint: rootx, max: 4.0}
    - {term: alive, value: 1.0}
  energy efficiency:
    - {term: control_energy, scale: -1.0, offset: 4.0}
    - {term: alive, value: 1.0}
termination:
  healthy:
    - {joint: rooty, min: -50, max: 50, degrees: true}
