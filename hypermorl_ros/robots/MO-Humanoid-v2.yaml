# MO-Humanoid-v2, the PGMORL benchmark's humanoid (paper §4.1): speed of the centre of mass
# against energy efficiency.  gymnasium's model (physics unchanged, a larger floor).  Its
# actions are not clipped: MuJoCo clamps the force to the control range, and the energy term
# reads the control as sent.  Its resets carry uniform noise of +-0.01.
name: MO-Humanoid-v2
description: a 3-D humanoid
model:
  mjcf: gymnasium:humanoid.xml
  edits:
    - {geom: floor, set: {size: [100, 100, 0.125]}}
control:
  frame_skip: 5          # 0.015 s a control step
  clip_action: false
episode:
  max_steps: 1000
  reset_noise: 0.01
observation:
  - qpos: {exclude_root: [x, y]}
  - qvel
  - cinert
  - cvel
  - qfrc_actuator
  # Always zero in the benchmark: MuJoCo 2 (mujoco-py) never computed them after a step,
  # which the statistics of the authors' pretrained models show (gym issue #1541).
  - cfrc_ext: {zeros: true}
objectives:
  speed:
    - {term: velocity, center_of_mass: true, axis: x, scale: 1.25}
    - {term: alive, value: 3.0}
  energy efficiency:
    - {term: control_energy, scale: -4.0, offset: 3.0}
    - {term: alive, value: 3.0}
termination:
  healthy:
    - {joint: root, axis: z, min: 1.0, max: 2.0, inclusive: true}
