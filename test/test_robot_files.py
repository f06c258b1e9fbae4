"""
The seven built-in problems are robot files that behave exactly as the Python definitions did.

``data/problem_trajectories.npz`` was recorded at commit 08b08d9 from the hand-written Python
problems (``envs/problems.py`` then) that the robot files in ``hypermorl_ros/robots/`` replace:
random actions, half the time beyond the control range, 600 steps of each problem (Humanoid
300) with its resets.  Each robot file's env reproduces every observation, objective vector,
termination and time limit of those recordings bit for bit, and compiles to the same MuJoCo
model (``data/robot_model_digests.json``: SHA-256 of ``mj_saveModel``, recorded then too).
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hypermorl_ros.envs import BUILTIN_PROBLEMS, make_env, problem_for
from hypermorl_ros.envs.batched import BatchedSimulator
from platform_bits import EXACT_BITS, REASON

DATA = Path(__file__).parent / "data"
RECORDED = np.load(DATA / "problem_trajectories.npz")
ROBOT_OF = {"MO-Swimmer-v2": "swimmer", "MO-HalfCheetah-v2": "half_cheetah",
            "MO-Walker2d-v2": "walker2d", "MO-Ant-v2": "ant", "MO-Hopper-v2": "hopper",
            "MO-Hopper-v3": "hopper", "MO-Humanoid-v2": "humanoid"}


@pytest.mark.skipif(not EXACT_BITS, reason=REASON)
@pytest.mark.parametrize("env_id", BUILTIN_PROBLEMS)
def test_robot_files_compile_to_the_models_of_the_python_builders(env_id: str) -> None:
    model = problem_for(env_id).build_model()
    buffer = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    digests = json.loads((DATA / "robot_model_digests.json").read_text())
    assert hashlib.sha256(buffer.tobytes()).hexdigest() == digests[ROBOT_OF[env_id]]


@pytest.mark.parametrize("env_id", BUILTIN_PROBLEMS)
def test_robot_files_reproduce_the_recorded_trajectories(env_id: str) -> None:
    """
    Reproduce the recording with the env and the batched simulator of each robot file.

    Off x86-64 (another CPU's last bits, then other trajectories) only the reset state and the
    first step are compared, within 1e-9.
    """
    recorded = {key.split("/", 1)[1]: RECORDED[key] for key in RECORDED.files
                if key.startswith(env_id + "/")}
    env = make_env(env_id)
    sim = BatchedSimulator(env_id, 1, num_threads=1)
    resets = iter(recorded["reset_observations"])
    first = next(resets)
    if not EXACT_BITS:
        np.testing.assert_allclose(env.reset(seed=11)[0], first, rtol=1e-9, atol=1e-9)
        obs, objectives, *_ = env.step(recorded["actions"][0])
        np.testing.assert_allclose(obs, recorded["observations"][0], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(objectives, recorded["objectives"][0], rtol=1e-9, atol=1e-9)
        return
    assert np.array_equal(env.reset(seed=11)[0], first)
    assert np.array_equal(sim.reset(0, seed=11), first)
    for t, action in enumerate(recorded["actions"]):
        obs, objectives, terminated, truncated, _ = env.step(action)
        b_obs, b_objectives, b_terminated, b_truncated = sim.step(action[None])
        for got in ((obs, objectives, terminated, truncated),
                    (b_obs[0], b_objectives[0], b_terminated[0], b_truncated[0])):
            assert np.array_equal(got[0], recorded["observations"][t]), t
            assert np.array_equal(got[1], recorded["objectives"][t]), t
            assert (bool(got[2]), bool(got[3])) == (recorded["terminated"][t],
                                                    recorded["truncated"][t]), t
        if terminated or truncated:
            expected = next(resets)
            assert np.array_equal(env.reset()[0], expected)
            assert np.array_equal(sim.reset(0), expected)
    assert next(resets, None) is None


def test_the_model_digest_follows_the_physics_not_the_looks() -> None:
    """A colour, a light or a camera keeps a robot's trained models; a gear or a damping not."""
    from hypermorl_ros.envs.robot_file import model_digest

    robot = problem_for("MO-Hopper-v2").robot
    looks = robot.spec()
    looks.geom("floor").rgba = [1.0, 0.0, 0.0, 1.0]
    looks.worldbody.add_light(pos=[0.0, 0.0, 3.0])
    looks.worldbody.add_camera(pos=[0.0, -3.0, 1.0])
    assert model_digest(looks.compile()) == robot.digest
    for change in (lambda s: s.actuators[0].gear.__setitem__(0, 201.0),
                   lambda s: s.joint("thigh_joint").damping.__setitem__(0, 41.0),
                   lambda s: s.geom("foot_geom").friction.__setitem__(0, 1.5),
                   lambda s: setattr(s.option, "timestep", 0.001),
                   lambda s: s.option.gravity.__setitem__(2, -1.62)):
        spec = robot.spec()
        change(spec)
        assert model_digest(spec.compile()) != robot.digest
    # A model trained before the digest took in the options carries the digest without them.
    assert robot.has_digest(model_digest(robot.spec().compile(), options=False))
    assert not robot.has_digest(model_digest(looks.compile(), options=False)[::-1])


def test_one_name_is_one_problem(tmp_path: Path) -> None:
    """Two robot files of one name must define one problem: the same model and objectives."""
    from hypermorl_ros.envs import load_problem
    from hypermorl_ros.envs.robot_file import RobotFileError

    examples = Path(__file__).resolve().parents[1] / "examples"
    for name in ("one", "two"):
        shutil.copytree(examples / "arm", tmp_path / name)
    text = (tmp_path / "two" / "arm.yaml").read_text()
    (tmp_path / "two" / "arm.yaml").write_text(
        text.replace("name: arm", "name: arm-name-test").replace("scale: -1.0,", "scale: -2.0,"))
    (tmp_path / "one" / "arm.yaml").write_text(text.replace("name: arm", "name: arm-name-test"))
    assert load_problem(tmp_path / "one" / "arm.yaml").env_id == "arm-name-test"
    with pytest.raises(RobotFileError, match="another robot named arm-name-test is already "
                       "loaded .*, with another objectives; give your robot another name"):
        load_problem(tmp_path / "two" / "arm.yaml")
    hopper = tmp_path / "two" / "arm.yaml"
    hopper.write_text(text.replace("name: arm", "name: MO-Hopper-v2"))
    with pytest.raises(RobotFileError, match="MO-Hopper-v2 is .*, with another model"):
        load_problem(hopper)


@pytest.mark.parametrize("edit, message", [
    (("gear: 25", "gear: heavy"), "gear must be a finite number, not 'heavy'"),
    (("ctrlrange: [-1, 1]}", "ctrlrange: [1, -1]}"), "ctrlrange must be [low, high]"),
    (("ctrlrange: [-1, 1]}", "ctrlrange: [-1]}"), "ctrlrange must be a list of 2 numbers"),
    (("frame_skip: 10", "frame_skip: 0"), "control.frame_skip must be a positive integer"),
    (("  urdf: arm.urdf\n", "  urdf: arm.urdf\n  total_mass: -3\n"), "total_mass must be > 0"),
    (("  urdf: arm.urdf\n", "  urdf: arm.urdf\n  total_mass: lots\n"),
     "total_mass must be a finite number"),
    (("urdf: arm.urdf", "urdf: missing.urdf"), "missing.urdf"),
    (("urdf: arm.urdf", "urdf: [arm.urdf]"), "give one model file"),
    (("name: arm\n", "name: arm\ncolour: red\n"), "unknown key(s) colour"),
    (("{joint: shoulder,", "{joint: hip,"), "the model has no joint 'hip'"),
    (("body: fingertip", "body: thumb"), "the model has no body 'thumb'; its bodies are"),
])
def test_a_bad_robot_file_is_one_line_naming_the_file(tmp_path: Path, edit, message) -> None:
    from hypermorl_ros.envs import load_problem
    from hypermorl_ros.envs.robot_file import RobotFileError

    shutil.copytree(Path(__file__).resolve().parents[1] / "examples" / "arm", tmp_path / "arm")
    path = tmp_path / "arm" / "arm.yaml"
    old, new = edit
    text = path.read_text()
    assert old in text, old
    # (renamed: the shipped arm's name is taken by another problem once that edit is made)
    path.write_text(text.replace(old, new, 1).replace("name: arm\n", "name: arm-bad\n"))
    with pytest.raises(RobotFileError) as refused:
        load_problem(path)
    line = str(refused.value)
    assert line.startswith(str(path)) and "\n" not in line and message in line, line


@pytest.mark.parametrize("shape", [(), (5,)], ids=["one env", "a batch"])
def test_objectives_add_their_terms_left_to_right_sharing_what_they_share(shape) -> None:
    """A shared term once, constants (alive) as numbers: the bits of adding arrays in order."""
    from types import SimpleNamespace

    from hypermorl_ros.envs.terms import Term, objective_sums, term_alive

    rng = np.random.default_rng(0)
    data = SimpleNamespace(qpos=rng.normal(size=(*shape, 3)) * 1e3)
    calls = []
    unique = [*(term_alive(None, {"term": "alive", "value": v}, "test", None)
                for v in (0.1, 1e-9)),
              Term(lambda data, *_: calls.append(1) or data.qpos[..., 0] / 3.0),
              Term(lambda data, *_: data.qpos[..., 1] * 0.7)]
    objectives = [[0, 2, 1], [2, 0, 1], [0, 1], [3], [3, 2]]  # alive first, last, only, ...
    got = objective_sums(unique, objectives)(data, None, None, 0.05)
    assert len(calls) == 1  # the shared term ran once
    for indices, value in zip(objectives, got):
        expected = None
        for i in indices:  # every term as an array, added left to right
            term = unique[i].value(data, None, None, 0.05)
            expected = term if expected is None else expected + term
        assert np.shape(value) == shape and np.array_equal(value, expected), indices


def test_termination_is_the_ranges_as_written_for_one_env_and_a_batch() -> None:
    """Strict, inclusive and one-sided bounds at and around their edges, NaN and infinities."""
    from types import SimpleNamespace

    from hypermorl_ros.envs.terms import HealthyRange, termination

    ranges = [HealthyRange(0, 0.4, None, False), HealthyRange(1, -1.0, 1.0, True),
              HealthyRange(2, None, 0.5, False)]
    edges = [-np.inf, -1.0, np.nextafter(-1.0, -2), 0.4, np.nextafter(0.4, 1), 0.5,
             np.nextafter(0.5, 0), 1.0, np.nextafter(1.0, 2), np.inf, np.nan, 0.0]
    states = np.array(np.meshgrid(edges, edges, edges)).reshape(3, -1).T

    def healthy(x, r):  # the range as a robot file says it
        low = r.low is None or (r.low <= x if r.inclusive else r.low < x)
        high = r.high is None or (x <= r.high if r.inclusive else x < r.high)
        return bool(low and high)

    for checked in (ranges, ranges[1:2], ranges[2:]):  # (one range is checked on its own)
        expected = np.array([not all(healthy(q[r.address], r) for r in checked)
                             for q in states])
        terminated = termination(checked)
        batch = terminated(None, SimpleNamespace(qpos=states))
        one = [bool(terminated(None, SimpleNamespace(qpos=q))) for q in states]
        assert np.array_equal(batch, expected) and np.array_equal(one, expected)
        assert expected.any() and not expected.all()


CUSTOM_TERMS = '''
from pathlib import Path
import numpy as np

Path(__file__).with_suffix(".imported").touch()  # (the test sees when this module runs)


def reach(model, data, action, axis=0):
    """The fingertip's coordinate on ``axis``: a number, or one per copy of a batch."""
    return data.xpos[..., model.body("fingertip").id, axis]


def two_numbers(model, data, action, axis=0):
    return np.zeros(2)
'''


def _custom_arm(folder: Path, function: str, name: str) -> Path:
    """Write the example arm into ``folder``, scored by a custom term of a module there."""
    shutil.copytree(Path(__file__).resolve().parents[1] / "examples" / "arm", folder / "arm")
    (folder / "my_terms.py").write_text(CUSTOM_TERMS)
    robot = folder / "arm" / "arm.yaml"
    robot.write_text(robot.read_text().replace("name: arm\n", f"name: {name}\n").replace(
        "    - {term: control_energy, scale: -1.0, offset: 1.0}",
        f"    - {{term: custom, function: \"{function}\", axis: 2}}"))
    return robot


def test_a_custom_term_scores_one_env_and_a_batch(tmp_path: Path, monkeypatch) -> None:
    from hypermorl_ros.envs import load_problem
    from hypermorl_ros.envs.robot_file import RobotFileError

    monkeypatch.syspath_prepend(str(tmp_path))
    robot = _custom_arm(tmp_path, "my_terms:reach", "arm-custom-test")
    env = make_env(str(robot))
    env.reset(seed=0)
    _, objectives, *_ = env.step(env.action_space.sample())
    fingertip = env.unwrapped.data.body("fingertip").xpos
    assert objectives[1] == fingertip[2]  # the function's number, as it returned it
    sim = BatchedSimulator(str(robot), 3, num_threads=1)
    for i in range(3):
        sim.reset(i, seed=i)
    _, batch, *_ = sim.step(np.zeros((3, 3)))
    assert batch.shape == (3, 2) and np.isfinite(batch).all()
    wrong = _custom_arm(tmp_path / "wrong", "my_terms:two_numbers", "arm-custom-wrong")
    env = make_env(str(wrong))
    env.reset(seed=0)
    with pytest.raises(RobotFileError, match=r"objectives.effort efficiency\[0\] \(custom\): "
                       r"my_terms:two_numbers returned shape \(2,\), one number per copy"):
        env.step(env.action_space.sample())
    missing = _custom_arm(tmp_path / "missing", "no_such_terms:reach", "arm-custom-missing")
    with pytest.raises(RobotFileError, match=r"arm.yaml: objectives.effort efficiency\[0\] "
                       r"\(custom\): cannot import no_such_terms:reach: No module named"):
        load_problem(missing)


def test_a_model_file_runs_no_custom_term_code_until_it_scores(tmp_path: Path) -> None:
    """Loading a model and serving its policy import nothing a robot file names."""
    robot = _custom_arm(tmp_path, "my_terms:reach", "arm-custom-serve")
    marker = tmp_path / "my_terms.imported"
    code = f"""
import sys
sys.path.insert(0, {str(tmp_path)!r})
from hypermorl_ros.training.untrained import untrained_model
untrained_model({str(robot)!r}).save({str(tmp_path / 'model.safetensors')!r})
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    marker.unlink()  # (writing the model read the robot file, which checks its imports)
    code = f"""
import sys
import numpy as np
sys.path.insert(0, {str(tmp_path)!r})
from hypermorl_ros.core.model_file import load_model
from hypermorl_ros.serving.policy_server import PolicyServer
server = PolicyServer(load_model({str(tmp_path / 'model.safetensors')!r}))
names = list(server.joints.names)
server.act(names, np.zeros(len(names)), np.zeros(len(names)), np.zeros(len(names)))
print("served", flush=True)
from pathlib import Path
assert not Path({str(marker)!r}).exists()
from hypermorl_ros.envs import model_problem
problem = model_problem(server.model)
model = problem.build_model()
import mujoco
data = mujoco.MjData(model)
problem.objectives(model, data, problem.progress(model, data), np.zeros(3), 0.02)
print("scored", Path({str(marker)!r}).exists())
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["served", "scored", "True"]


def _tetrahedron_stl() -> bytes:
    """Return a binary STL of a small tetrahedron."""
    import struct

    corners = [(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.1)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    data = b"\0" * 80 + struct.pack("<I", len(faces))
    for face in faces:
        data += struct.pack("<3f", 0, 0, 0)
        data += b"".join(struct.pack("<3f", *corners[i]) for i in face) + b"\0\0"
    return data


def test_a_model_of_several_files_in_folders_is_carried_whole(tmp_path: Path) -> None:
    """An <include> in a subfolder, a mesh under meshdir and one a folder up: all recorded."""
    from hypermorl_ros.envs.robot_file import RobotFileError, load_robot, robot_from_record

    robot = tmp_path / "robot"
    for folder in ("meshes", "parts"):
        (robot / folder).mkdir(parents=True)
    (robot / "meshes" / "tet.stl").write_bytes(_tetrahedron_stl())
    (tmp_path / "shared.stl").write_bytes(_tetrahedron_stl())
    (robot / "parts" / "leg.xml").write_text(
        '<mujoco><worldbody><body name="leg" pos="0 0 1">'
        '<joint name="hinge" type="hinge" axis="0 1 0"/><geom type="mesh" mesh="tet"/>'
        '<geom type="mesh" mesh="shared" pos="0.2 0 0"/></body></worldbody></mujoco>')
    (robot / "robot.xml").write_text(
        '<mujoco><compiler meshdir="meshes"/><asset><mesh name="tet" file="tet.stl"/>'
        '<mesh name="shared" file="../../shared.stl"/></asset><include file="parts/leg.xml"/>'
        '<actuator><motor joint="hinge" ctrlrange="-1 1" ctrllimited="true"/></actuator>'
        '</mujoco>')
    (robot / "robot.yaml").write_text(
        "name: folders-test\nmodel:\n  mjcf: robot.xml\nobservation:\n  - qpos\n  - qvel\n"
        "objectives:\n  effort:\n    - {term: control_energy}\n"
        "  angle:\n    - {term: position, joint: hinge}\n")
    loaded = load_robot(robot / "robot.yaml")
    assert sorted(loaded.assets) == ["meshes/../../shared.stl", "meshes/tet.stl",
                                     "parts/leg.xml", "robot.xml"]
    record = loaded.record()
    shutil.rmtree(robot)
    (tmp_path / "shared.stl").unlink()  # (another machine: only the model file's record)
    rebuilt = robot_from_record(record, "model.safetensors")
    assert rebuilt.digest == loaded.digest and rebuilt.compile().nmesh == 2
    record["assets"].pop("parts/leg.xml")
    with pytest.raises(RobotFileError, match=r"mjcf robot.xml does not load: .*'parts/leg.xml'"):
        robot_from_record(record, "model.safetensors")
