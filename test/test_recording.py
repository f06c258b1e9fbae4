"""
MCAP recording by the controller.

No loss at 1 kHz, two independent readers, SIGINT/SIGKILL, and replay republishing every
message.
"""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from hypermorl_ros.ros.recording.bag import read_recording
from hypermorl_ros.ros.recording.message_definitions import message_definition
from paths import BIN
from ros_helpers import SWIMMER_JOINTS, probe_node, start_node, stop_node

pytestmark = pytest.mark.ros

RATE_HZ = 1000
CONTROLLER = "recording_controller"  # the node name it runs under


def _publish_at_rate(probe, publisher, count: int, rng) -> None:
    period = 1.0 / RATE_HZ
    start = time.perf_counter()
    for i in range(count):
        msg = JointState(name=list(SWIMMER_JOINTS))
        msg.header.stamp = probe.node.get_clock().now().to_msg()
        msg.position = rng.uniform(-1, 1, 5).tolist()
        msg.velocity = rng.uniform(-1, 1, 5).tolist()
        publisher.publish(msg)
        while time.perf_counter() < start + (i + 1) * period:
            pass


def _record(tmp_path: Path, model: Path, count: int, stop_signal: int) -> tuple[Path, int]:
    """
    Run a recording controller, feed it ``count`` joint states at 1 kHz, stop it.

    The controller runs under a node name of its own (``-r __node:=``), as a launch may name
    it: the replay finds its active preference all the same.
    """
    bag = tmp_path / "run.mcap"
    controller = start_node("controller", f"model:={model}", f"record:={bag}",
                            "use_sim_time:=false", "state_timeout:=5.0", name=CONTROLLER,
                            log=tmp_path / "controller.log")
    rng = np.random.default_rng(0)
    try:
        with probe_node() as probe:
            states = probe.node.create_publisher(JointState, "/joint_states",
                                                 QoSProfile(depth=1000))
            prefs = probe.node.create_publisher(Float64MultiArray, "/preference",
                                                QoSProfile(depth=10))
            assert probe.spin_until(lambda: states.get_subscription_count() >= 2
                                    and prefs.get_subscription_count() >= 2, timeout=60)
            prefs.publish(Float64MultiArray(data=[1.0, 0.0]))
            _publish_at_rate(probe, states, count // 2, rng)
            for rejected in ([float("nan"), 1.0], [-0.5, 1.5]):  # start no segment
                prefs.publish(Float64MultiArray(data=rejected))
            prefs.publish(Float64MultiArray(data=[0.0, 1.0]))
            _publish_at_rate(probe, states, count - count // 2, rng)
            probe.spin_for(1.0)  # deliveries drain; the flush timer hands chunks to the OS
    finally:
        code = stop_node(controller, stop_signal)
    return bag, code


@pytest.mark.slow
def test_sigint_finalizes_a_lossless_1khz_recording_readable_by_two_readers(
        tmp_path, untrained_model_file) -> None:
    count = 3000
    bag, code = _record(tmp_path, untrained_model_file(), count, signal.SIGINT)
    assert code == 0
    recording = read_recording(bag)
    assert not recording.truncated and recording.profile == "ros2"
    counts = {topic: sum(m.topic == topic for m in recording.messages)
              for topic in recording.topics}
    assert counts["/joint_states"] == count          # nothing lost at 1 kHz
    assert counts["/preference"] == 4                # two of them rejected
    assert counts["/effort_controller/commands"] > 0
    assert recording.metadata["hypermorl"]["env_id"] == "MO-Swimmer-v2"
    assert len(recording.metadata["hypermorl"]["model_sha256"]) == 64
    channel_meta = recording.channels["/joint_states"][1]
    assert channel_meta["topic_type_hash"].startswith("RIHS01_")
    assert "reliability: reliable" in channel_meta["offered_qos_profiles"]

    # Reader 1: mcap_ros2 decodes every message from the embedded ros2msg schemas.
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(bag, "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        decoded = [d for _, _, _, d in reader.iter_decoded_messages()]
    assert len(decoded) == len(recording.messages)
    assert any(getattr(d, "name", None) == SWIMMER_JOINTS for d in decoded)

    # Reader 2: rosbags, with its own CDR implementation and the Jazzy type store.
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        messages = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    assert len(messages) == len(recording.messages)

    # replay --info: one segment per preference the controller served (the starting one
    # labelled), none for the two it rejected, and the objectives by name.
    info = subprocess.run([str(BIN / "hypermorl-replay"), str(bag), "--info"],
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 0 and "/joint_states" in info.stdout
    lines = info.stdout.splitlines()
    rows = [line.split()[:3] for line in lines[lines.index(next(
        line for line in lines if line.startswith("preference segments"))) + 2:]]
    assert rows == [["start", "[0.500,", "0.500]"], ["1", "[1.000,", "0.000]"],
                    ["2", "[0.000,", "1.000]"]], info.stdout
    assert "speed" in info.stdout and "energy efficiency" in info.stdout
    # Every rejected preference is logged, not only the first of a second.
    log = (tmp_path / "controller.log").read_text()
    assert "rejected preference [nan, 1.0]" in log and "rejected preference [-0.5, 1.5]" in log

    # Replay republishes every recorded message.
    received: dict[str, int] = {}
    with probe_node("listener") as probe:
        for topic, msg_type in (("/joint_states", JointState), ("/preference", Float64MultiArray),
                                ("/effort_controller/commands", Float64MultiArray)):
            probe.node.create_subscription(
                msg_type, topic,
                lambda _, t=topic: received.__setitem__(t, received.get(t, 0) + 1),
                QoSProfile(depth=10000))
        # The active preference was recorded latched: a latched reader (as the preference
        # tool's and the demo's) matches the replay only if the replay publishes it latched.
        probe.node.create_subscription(
            Float64MultiArray, f"/{CONTROLLER}/active_preference",
            lambda _: received.__setitem__("latched", received.get("latched", 0) + 1),
            QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        # Half speed: one Python subscriber takes a few thousand messages a second.
        replay = subprocess.Popen([str(BIN / "hypermorl-replay"), str(bag), "--rate", "0.5",
                                   "--wait", "30"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert probe.spin_until(lambda: replay.poll() is not None
                                and received.get("/joint_states", 0) >= count, timeout=120)
        probe.spin_for(0.5)
        out, err = replay.communicate()
    assert replay.returncode == 0, err
    listened = {"/joint_states", "/preference", "/effort_controller/commands"}
    assert received.pop("latched") == counts[f"/{CONTROLLER}/active_preference"], (out, err)
    assert received == {t: c for t, c in counts.items() if c and t in listened}, (out, err)


@pytest.mark.slow
def test_sigkill_leaves_a_readable_recording(tmp_path, untrained_model_file) -> None:
    count = 2000
    bag, _ = _record(tmp_path, untrained_model_file(), count, signal.SIGKILL)
    recording = read_recording(bag)
    assert recording.truncated
    states = [m for m in recording.messages if m.topic == "/joint_states"]
    # Everything up to the last complete chunk (64 KiB) survives.
    assert len(states) >= count // 2
    for message in states:
        deserialize_message(message.data, JointState)
    info = subprocess.run([str(BIN / "hypermorl-replay"), str(bag), "--info"],
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 0 and "TRUNCATED" in info.stdout

    # An indexed reader refuses the cut file; --recover writes a finalized copy it reads.
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    with pytest.raises(Exception):
        with AnyReader([bag], default_typestore=store) as reader:
            list(reader.messages())
    fixed = tmp_path / "recovered.mcap"
    done = subprocess.run([str(BIN / "hypermorl-replay"), str(bag), "--recover", str(fixed)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and f"recovered {len(recording.messages)} messages" in done.stdout
    with AnyReader([fixed], default_typestore=store) as reader:
        recovered = [(c.topic, reader.deserialize(raw, c.msgtype))
                     for c, _, raw in reader.messages()]
    assert len(recovered) == len(recording.messages)
    assert [m.position.tolist() for t, m in recovered if t == "/joint_states"] == [
        list(deserialize_message(m.data, JointState).position) for m in states]
    assert not read_recording(fixed).truncated

    # --topics: a relative name picks the topic in any namespace; one not there is an error.
    info = subprocess.run([str(BIN / "hypermorl-replay"), str(fixed), "--info", "--topics",
                           "joint_states"], capture_output=True, text=True, timeout=60)
    assert info.returncode == 0 and f"messages: {len(states)}" in info.stdout, info.stdout
    missing = subprocess.run([str(BIN / "hypermorl-replay"), str(fixed), "--topics", "odom"],
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode == 2
    assert missing.stderr.strip().splitlines() == [
        f"error: {fixed} has no topic odom (it has "
        + ", ".join(sorted(read_recording(fixed).topics)) + ")"], missing.stderr


def test_a_preference_changed_at_once_leaves_the_first_one_recorded(
        tmp_path, untrained_model_file) -> None:
    """
    The starting preference is in the recording even when another follows at once.

    The active preference is latched with a history of one, and a late-matched reader is
    handed the history asynchronously: with the recorder started after the first announcement,
    the next one overwrote it in 14 of 30 runs of this test's loop.  So the controller
    announces only after its recorder has matched; ten controllers change their preference as
    soon as they are configured.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from hypermorl_ros.ros.controller import Controller

    model = untrained_model_file("MO-Swimmer-v2")
    recorded = []
    for trial in range(10):
        context = Context()
        rclpy.init(context=context, args=["controller", "--ros-args", "-r",
                                          f"__node:=first_{trial}"])
        try:
            node = Controller(context=context, parameter_overrides=[
                Parameter("model", value=str(model)), Parameter("use_sim_time", value=False),
                Parameter("record", value=str(tmp_path / f"{trial}.mcap"))])
            assert node.set_parameters([Parameter("preference", value=[1.0, 0.0])])[0] \
                .successful
            node.close()
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
        recording = read_recording(tmp_path / f"{trial}.mcap")
        recorded.append([deserialize_message(m.data, Float64MultiArray).data.tolist()
                         for m in recording.messages
                         if m.topic == f"/first_{trial}/active_preference"])
    assert recorded == [[[0.5, 0.5], [1.0, 0.0]]] * 10


def test_the_recorder_names_the_topics_it_has_not_matched(tmp_path) -> None:
    import rclpy
    from rclpy.context import Context

    from hypermorl_ros.ros.interfaces import LATCHED_QOS
    from hypermorl_ros.ros.recording.recorder import TopicRecorder

    context = Context()
    rclpy.init(context=context)
    try:
        recorder = TopicRecorder(context, "/", "matcher", tmp_path / "run.mcap",
                                 [("/published", Float64MultiArray, LATCHED_QOS),
                                  ("/silent", Float64MultiArray, LATCHED_QOS)], {})
        node = rclpy.create_node("publisher", context=context)
        node.create_publisher(Float64MultiArray, "/published", LATCHED_QOS)
        assert recorder.wait_until_matched(["/published"], timeout=30) == []  # (at once)
        assert recorder.wait_until_matched(["/published", "/silent"], timeout=0.1) == [
            "/silent"]
        recorder.close()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_replay_refuses_a_file_that_is_not_mcap(tmp_path) -> None:
    for name, content in (("notes.mcap", b"hello, not a recording\n"), ("empty.mcap", b"")):
        (tmp_path / name).write_bytes(content)
        for args in (["--info"], []):
            done = subprocess.run([str(BIN / "hypermorl-replay"), str(tmp_path / name), *args],
                                  capture_output=True, text=True, timeout=60)
            assert done.returncode == 2, done.stdout + done.stderr
            assert done.stderr.strip().splitlines() == [
                f"error: {tmp_path / name} is not an MCAP recording (it does not start with "
                "the MCAP magic bytes)"]


def test_recording_without_an_ament_index_is_a_clear_error(monkeypatch) -> None:
    """The message definitions come from the ament index; without one, say how to set it."""
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    message_definition.cache_clear()
    with pytest.raises(ValueError, match="set AMENT_PREFIX_PATH"):
        message_definition("std_msgs/msg/Float64MultiArray")
