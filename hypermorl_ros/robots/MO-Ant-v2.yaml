# MO-Ant-v2, the PGMORL benchmark's ant (paper §4.1): velocity along x against velocity along
# y, each with the same energy term.  gymnasium's model with gear 100 and a larger floor; no
# contact forces in the observation, and episodes end only on a non-finite state.
name: MO-Ant-v2
description: a four-legged walker in 3-D
model:
  mjcf: gymnasium:ant.xml
  edits:
    - {actuators: all, set: {gear: 100}}
    - {geom: floor, set: {size: [300, 300, 300]}}
control:
  frame_skip: 5          # 0.05 s a control step
  clip_action: true
  # The benchmark reads the torso's position as mj_step leaves it (from before the last
  # substep), not re-derived for the new state.
  forward_after_step: false
episode:
  max_steps: 500
observation:
  - qpos: {exclude_root: [x, y]}
  - qvel
objectives:
  x velocity:
    - {term: velocity, body: torso, axis: x}
    - {term: control_energy, scale: -0.5, offset: 1.0}
  y velocity:
    - {term: velocity, body: torso, axis: y}
    - {term: control_energy, scale: -0.5, offset: 1.0}
termination:
  not_finite: true
