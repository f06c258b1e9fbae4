"""
A sim bridge and a controller, optionally in a namespace (for a full ROS 2 install).

    ros2 launch hypermorl_ros demo.launch.py
    ros2 launch hypermorl_ros demo.launch.py namespace:=r1 problem:=MO-Swimmer-v2 \
        model:=/path/to/model.pt lockstep:=true
    ros2 topic pub --once /r1/preference std_msgs/msg/Float64MultiArray "{data: [0.8, 0.2]}"

Both nodes read the package's parameter files (``config/sim_bridge.yaml``,
``config/controller.yaml``); the arguments below override them.  Every topic is relative, so
the namespace moves the pair, its ``clock`` included.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

ARGUMENTS = {
    "namespace": ("", "namespace of the bridge and controller pair (e.g. r1)"),
    "problem": ("MO-Hopper-v2", "the benchmark problem the bridge simulates"),
    "model": ("", "model file or run folder (empty: the shipped model of the problem)"),
    "lockstep": ("false", "true: one control step per command instead of real time"),
    "real_time_factor": ("1.0", "real time: simulate at this multiple of real time"),
    "preference_ramp_time": ("0.0", "seconds over which a new preference is ramped in"),
    "record": ("", "MCAP recording: a .mcap path or a directory (empty: off)"),
}


def generate_launch_description() -> LaunchDescription:
    config = PathJoinSubstitution([FindPackageShare("hypermorl_ros"), "config"])
    arg = {name: LaunchConfiguration(name) for name in ARGUMENTS}
    bridge = Node(
        package="hypermorl_ros", executable="sim_bridge", name="sim_bridge",
        namespace=arg["namespace"], output="screen",
        parameters=[PathJoinSubstitution([config, "sim_bridge.yaml"]),
                    {"problem": arg["problem"], "lockstep": arg["lockstep"],
                     "real_time_factor": arg["real_time_factor"]}])
    controller = Node(
        package="hypermorl_ros", executable="controller", name="controller",
        namespace=arg["namespace"], output="screen",
        parameters=[PathJoinSubstitution([config, "controller.yaml"]),
                    {"model": arg["model"], "problem": arg["problem"], "record": arg["record"],
                     "preference_ramp_time": arg["preference_ramp_time"],
                     "use_sim_time": True}])
    declared = [DeclareLaunchArgument(name, default_value=default, description=text)
                for name, (default, text) in ARGUMENTS.items()]
    return LaunchDescription([*declared, bridge, controller])
