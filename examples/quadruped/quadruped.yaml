# A quadruped of your own, as a robot file: run forward fast, or spend little energy.
# The model is examples/quadruped/quadruped.xml (written for this example); the objectives
# come from the term library (docs/robots.md).
name: quadruped
description: a 5 kg quadruped with hip and knee motors on each leg
model:
  mjcf: quadruped.xml
control:
  frame_skip: 4            # 0.005 s physics steps: a control step every 20 ms (50 Hz)
episode:
  max_steps: 500           # 10 s
  reset_noise: 0.01        # uniform, on every joint position and velocity
observation:
  - qpos: {exclude_root: [x, y]}   # the policy never sees where it is on the floor
  - qvel: {clip: 20}
objectives:
  speed:                   # forward velocity of the torso (m/s), plus 1 for each step it stands
    - {term: velocity, body: torso, axis: x}
    - {term: alive, value: 1.0}
  energy efficiency:       # 2 - Σa²/4 a step: 2 for no effort, 0 for all eight motors at full
    - {term: control_energy, scale: -0.25, offset: 2.0}
termination:
  healthy:
    - {joint: root, axis: z, min: 0.14}  # the torso touches the floor: fallen
  not_finite: true
training:                  # hypermorl-train --robot examples/quadruped/quadruped.yaml
  total_steps: 10000000
