# controller parameters:  ros2 run hypermorl_ros controller --ros-args --params-file config/controller.yaml
controller:
  ros__parameters:
    model: ""                      # model file / run folder / reference checkpoint; "" = shipped default
    preference: [0.5, 0.5]         # initial preference ω (normalized to sum 1)
    preference_ramp_time: 0.0      # s (of joint-state stamps) over which ω moves linearly to a newly published one
    state_timeout: 0.5             # joint states older than this (s) give zero efforts
    record: ""                     # MCAP: a .mcap path, a directory (stamped file), or "" (off)
    command_topic: /effort_controller/commands
    use_sim_time: true             # follow /clock from sim_bridge
