# sim_bridge parameters:  ros2 run hypermorl_ros sim_bridge --ros-args --params-file config/sim_bridge.yaml
/**/sim_bridge:
  ros__parameters:
    robot: ""                      # a robot file to simulate ("" = the built-in `problem`)
    problem: MO-Hopper-v2          # with robot "": any of the seven built-in problems
    lockstep: false                # true: one control step per received command
    real_time_factor: 1.0          # real-time mode: simulate at this multiple of real time
    command_timeout: 0.5           # s without a command before efforts drop to zero
    answer_wait: 0.25              # real time: s a due step waits for the answer to its state (0: never)
    command_topic: effort_controller/commands   # relative: follows the namespace
    seed: 0                        # reset seed (for robots whose episodes reset with noise, e.g. Humanoid)
    start_paused: false            # true: wait for ~/pause false before stepping
    pause_at_episode_end: false    # true: hold after every episode (the next is reset)
    republish_period: 0.5          # while waiting for a command, re-publish the state after this long (s)
