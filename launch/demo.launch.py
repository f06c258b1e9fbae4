"""
A sim bridge and a controller, optionally in a namespace (for a full ROS 2 install).

    ros2 launch hypermorl_ros demo.launch.py
    ros2 launch hypermorl_ros demo.launch.py namespace:=r1 problem:=MO-Swimmer-v2 \
        model:=/path/to/run lockstep:=true
    ros2 launch hypermorl_ros demo.launch.py robot:=/path/to/robot.yaml model:=/path/to/run
    ros2 topic pub --once /r1/preference std_msgs/msg/Float64MultiArray "{data: [0.8, 0.2]}"

Both nodes read the package's parameter files (``config/sim_bridge.yaml``,
``config/controller.yaml``); the arguments below override them.  Every topic is relative, so
the namespace moves the pair, its ``clock`` included.
"""

from pathlib import Path

import yaml
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

ARGUMENTS = {
    "namespace": ("", "namespace of the bridge and controller pair (e.g. r1)"),
    "robot": ("", "a robot file for the bridge to simulate (empty: the built-in problem)"),
    "problem": ("MO-Hopper-v2", "the built-in problem the bridge simulates without robot"),
    "model": ("", "model file or run folder (empty: the shipped model of the robot or problem)"),
    "lockstep": ("false", "true: one control step per command instead of real time"),
    "real_time_factor": ("1.0", "real time: simulate at this multiple of real time"),
    "preference_ramp_time": ("0.0", "seconds over which a new preference is ramped in"),
    "record": ("", "MCAP recording: a .mcap path or a directory (empty: off)"),
}


def robot_name(robot_file: str) -> str:
    """Return the name in a robot file (its shipped model's name), or '' for no file."""
    return str(yaml.safe_load(Path(robot_file).read_text())["name"]) if robot_file else ""


def pair(context) -> list[Node]:
    """Return the bridge and the controller, the model resolved from the arguments given."""
    config = PathJoinSubstitution([FindPackageShare("hypermorl_ros"), "config"])
    arg = {name: LaunchConfiguration(name) for name in ARGUMENTS}
    # the model, else the shipped model of the bridge's robot file, else of its problem
    model = (arg["model"].perform(context) or robot_name(arg["robot"].perform(context))
             or arg["problem"].perform(context))
    bridge = Node(
        package="hypermorl_ros", executable="sim_bridge", name="sim_bridge",
        namespace=arg["namespace"], output="screen",
        parameters=[PathJoinSubstitution([config, "sim_bridge.yaml"]),
                    {"robot": arg["robot"], "problem": arg["problem"],
                     "lockstep": arg["lockstep"],
                     "real_time_factor": arg["real_time_factor"]}])
    controller = Node(
        package="hypermorl_ros", executable="controller", name="controller",
        namespace=arg["namespace"], output="screen",
        parameters=[PathJoinSubstitution([config, "controller.yaml"]),
                    {"model": model, "record": arg["record"],
                     "preference_ramp_time": arg["preference_ramp_time"],
                     "use_sim_time": True}])
    return [bridge, controller]


def generate_launch_description() -> LaunchDescription:
    declared = [DeclareLaunchArgument(name, default_value=default, description=text)
                for name, (default, text) in ARGUMENTS.items()]
    return LaunchDescription([*declared, OpaqueFunction(function=pair)])
