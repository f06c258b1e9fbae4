# An arm from a URDF, as a robot file: hold the fingertip on a target, or spend little effort.
# Holding the arm up against gravity costs effort, letting it hang costs none: the Pareto
# front runs from a precise, effortful reach to a limp arm.  The model is
# examples/arm/arm.urdf, compiled by MuJoCo; the robot file adds what URDF cannot say (motors,
# which geoms collide) and the objectives from the term library (docs/robots.md).
name: arm
description: a three-joint planar arm (URDF) reaching for a fixed point
model:
  urdf: arm.urdf
  actuators:               # URDF has no motors: joint, gear (N m at full control), range
    - {joint: shoulder, gear: 25, ctrlrange: [-1, 1]}
    - {joint: elbow, gear: 12, ctrlrange: [-1, 1]}
    - {joint: wrist, gear: 5, ctrlrange: [-1, 1]}
  edits:
    - {geoms: all, set: {contype: 0, conaffinity: 0}}   # the links pass through each other
control:
  frame_skip: 10           # 2 ms physics steps: a control step every 20 ms (50 Hz)
episode:
  max_steps: 250           # 5 s
  reset_noise: 0.05        # uniform, on every joint angle and velocity
observation:
  - qpos
  - qvel: {clip: 20}
objectives:
  precision:               # 1 - distance/1.5 m: 1 with the fingertip on the target
    - {term: distance, body: fingertip, target: [0.5, 0.0, 1.4], scale: -0.6667, offset: 1.0}
  effort efficiency:       # 1 - Σa²: 1 for no effort, about 0.7 to hold the arm out level
    - {term: control_energy, scale: -1.0, offset: 1.0}
training:                  # hypermorl-train --robot examples/arm/arm.yaml
  total_steps: 3000000
