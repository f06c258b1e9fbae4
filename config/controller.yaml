# controller parameters:  ros2 run hypermorl_ros controller --ros-args --params-file config/controller.yaml
/**/controller:
  ros__parameters:
    model: ""                      # model file, run folder (it carries its robot) or a shipped model's name ("" = MO-Hopper-v2)
    # preference: [0.8, 0.2]       # initial preference ω (normalized; default: equal weights)
    preference_ramp_time: 0.0      # s (of joint-state stamps) over which ω moves linearly to a newly published one (hoppers: 2.0 falls less, see hypermorl-steering)
    blend_in_steps: 0              # control steps over which the command moves to the policy's on activation, a model swap or a preference jump (0: off)
    max_command_change: 0.0        # the most a command entry may change in one control step, in control units (0: no limit)
    state_timeout: 0.5             # joint states stamped further than this (s) from the clock, behind or ahead, give zero efforts
    record: ""                     # MCAP: a .mcap path, a directory (stamped file), or "" (off)
    command_topic: effort_controller/commands   # relative: follows the namespace
    # joints: [x, z, pitch, hip, knee, ankle]  # the robot's names for all the model's joints, in its order (MO-Hopper-v2's 6)
    autostart: true                # configure and activate at start (false: wait for a lifecycle manager's transitions)
    use_sim_time: true             # follow the sim_bridge clock of this namespace
