"""
Robot files: one YAML file says everything a multi-objective problem is.

A robot file names the MuJoCo model (an MJCF, or a URDF that MuJoCo compiles, with actuators
added where it has none, and edits of the model's elements), the objectives as sums of terms
from the library in :mod:`hypermorl_ros.envs.terms`, the observation, the health checks that
end an episode, the control rate and the episode's length and reset noise.  The trainer, the
evaluator, the sim bridge and the controller all build their problem from it, through
:meth:`Robot.problem`, so training and serving observe, score and end episodes with the same
functions.  The seven benchmark problems are robot files too (``hypermorl_ros/robots/``).

Every key is documented in ``docs/robots.md``; anything wrong (an unknown key, a joint the
model lacks, a model that does not compile) is a :class:`RobotFileError` with one line that
says where.  A model file carries its robot: the file's text, the model files it read, and a
digest of the compiled model (:func:`model_digest`), so a served model and a simulated robot
that differ are named in one line.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import importlib.util
import json
import os
import re
import tempfile
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import yaml

from hypermorl_ros.core import robot_layout
from hypermorl_ros.core.robot_layout import JointMap, RobotLayout
from hypermorl_ros.envs import terms
from hypermorl_ros.envs.problems import Problem
from hypermorl_ros.envs.terms import RobotFileError, finite_number

# The built-in robot files (the seven benchmark problems), shipped with the package.
BUILTIN_DIR = Path(__file__).resolve().parents[1] / "robots"
# ``gymnasium:FILE`` names a model file bundled with gymnasium (the benchmark's robots).
# (found without importing gymnasium, which a serving process does not need)
GYMNASIUM_ASSETS = (Path(importlib.util.find_spec("gymnasium").submodule_search_locations[0])
                    / "envs" / "mujoco" / "assets")
GYMNASIUM_PREFIX = "gymnasium:"

TOP_LEVEL = {"name", "description", "model", "objectives", "observation", "termination",
             "control", "episode", "training"}
NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class Robot:
    """
    A parsed, checked robot file.

    ``text`` is the file as written and ``assets`` the model files it reads (name relative to
    the robot file -> bytes; none for ``gymnasium:`` models), so a robot can be rebuilt from a
    model file alone, on another machine.  ``path`` is where it was read from, if anywhere.
    """

    name: str
    text: str = field(repr=False)
    assets: dict[str, bytes] = field(repr=False)
    values: dict[str, Any] = field(repr=False)
    path: Path | None = None

    def __str__(self) -> str:
        return self.name

    def __reduce__(self):
        """Pickle as the file's text and model files (another process compiles its own)."""
        return (Robot, (self.name, self.text, self.assets, self.values, self.path))

    # -- the model --------------------------------------------------------------------------

    def spec(self) -> mujoco.MjSpec:
        """Return the model's :class:`mujoco.MjSpec` with the file's actuators and edits."""
        section = self.values["model"]
        source, kind = _model_source(section, self._where("model"))
        try:
            if source.startswith(GYMNASIUM_PREFIX):
                bundled = GYMNASIUM_ASSETS / source.removeprefix(GYMNASIUM_PREFIX)
                spec = mujoco.MjSpec.from_file(str(bundled))
            else:
                spec = _spec_from_assets(self.assets, source)
        except (ValueError, KeyError, UnicodeDecodeError) as exc:
            raise RobotFileError(f"{self._where('model')}: {kind} {source} does not load: "
                                 f"{_one_line(exc)}") from None
        if section.get("floating_base") is True:
            _add_free_joint(spec, self._where("model.floating_base"))
        if "floor" in section:
            _add_floor(spec, section["floor"], self._where("model.floor"))
        for i, actuator in enumerate(section.get("actuators", [])):
            _add_actuator(spec, actuator, self._where(f"model.actuators[{i}]"))
        for i, edit in enumerate(section.get("edits", [])):
            _apply_edit(spec, edit, self._where(f"model.edits[{i}]"))
        if "total_mass" in section:
            spec.compiler.settotalmass = -1.0  # scaled after compiling (mj_setTotalmass)
        return spec

    def compile(self) -> mujoco.MjModel:
        """Return a fresh compiled model (cached and copied: a caller may change its copy)."""
        return copy.deepcopy(self._compiled)

    @functools.cached_property
    def _compiled(self) -> mujoco.MjModel:
        spec = self.spec()
        try:
            model = spec.compile()
        except ValueError as exc:
            raise RobotFileError(f"{self._where('model')}: does not compile: "
                                 f"{_one_line(exc)}") from None
        total = finite_number(self.values["model"], "total_mass", self._where("model"))
        if total is not None:
            if total <= 0:
                raise RobotFileError(f"{self._where('model')}: total_mass must be > 0, not "
                                     f"{total:g}")
            mujoco.mj_setTotalmass(model, total)
            mujoco.mj_setConst(model, mujoco.MjData(model))
        if model.nu == 0:
            raise RobotFileError(f"{self._where('model')}: the robot has no actuators; add "
                                 "them under model.actuators (joint, gear, ctrlrange)")
        return model

    @functools.cached_property
    def digest(self) -> str:
        """Return the digest of the compiled model (:func:`model_digest`)."""
        return model_digest(self._compiled)

    def has_digest(self, digest: str | None) -> bool:
        """
        Tell whether ``digest`` is this robot's: today's, or as older model files recorded it.

        Models trained before the digest took in the physics options (``model.opt``) carry the
        digest without them, which is accepted too.
        """
        return digest in (self.digest, model_digest(self._compiled, options=False))

    # -- the problem ------------------------------------------------------------------------

    @functools.cached_property
    def problem(self) -> Problem:
        """Return the problem this file defines, bound to its compiled model."""
        model, values = self._compiled, self.values
        parts = [_observation_part(model, item, self._where(f"observation[{i}]"))
                 for i, item in enumerate(values["observation"])]
        tracked = terms.Tracked()
        built: dict[str, terms.Term] = {}  # one per distinct entry (a shared one runs once)
        indices = []
        for name, entries in values["objectives"].items():
            indices.append([])
            for i, entry in enumerate(entries):
                key = json.dumps(entry, sort_keys=True, default=repr)
                if key not in built:
                    built[key] = _term(model, entry, self._where(f"objectives.{name}[{i}]"),
                                       tracked)
                indices[-1].append(list(built).index(key))
        objective_sums = terms.objective_sums(list(built.values()), indices)
        fields = {f for part in parts for f in part.fields}
        fields.update(f for term in built.values() for f in term.fields)
        section = values.get("termination", {})
        ranges = [terms.health_check(model, entry, self._where(f"termination.healthy[{i}]"))
                  for i, entry in enumerate(section.get("healthy", []))]
        control, episode = values.get("control", {}), values.get("episode", {})
        observed = {f for part in parts for f in part.fields}
        derive = control.get("forward_after_step", "auto")
        derive = bool(fields) if derive == "auto" else derive

        reads = tuple(part.read for part in parts)

        def observe(model: mujoco.MjModel, data: terms.Data) -> np.ndarray:
            return robot_layout.observe(reads, data)

        def objectives(model: mujoco.MjModel, data: terms.Data, before: np.ndarray,
                       action: np.ndarray, dt: float) -> np.ndarray:
            values = objective_sums(data, before, action, dt)
            if data.qpos.ndim == 1:  # one env: its numbers in a vector (np.stack takes 4 µs)
                return np.array(values, dtype=np.float64)
            return np.stack(values, axis=-1)

        return Problem(
            env_id=self.name, robot=self,
            observation_labels=tuple(lab for part in parts for lab in part.labels),
            observation_coordinates=(None if any(p.coordinates is None for p in parts)
                                     else tuple(p.coordinates for p in parts)),
            frame_skip=int(control.get("frame_skip", 1)),
            objective_names=tuple(values["objectives"]), observe=observe,
            progress=tracked.progress(),
            objectives=objectives, terminated=terms.termination(
                ranges, bool(section.get("not_finite", False))),
            max_episode_steps=int(episode.get("max_steps", 1000)),
            clip_action=bool(control.get("clip_action", True)),
            reset_noise=float(episode.get("reset_noise", 0.0)),
            forward_after_step=derive, observe_needs_forward=bool(observed),
            derived_fields=tuple(sorted(fields)))

    @functools.cached_property
    def layout(self) -> RobotLayout | None:
        """
        Return what serving needs of the robot (``core/robot_layout.py``); model files carry it.

        None for a robot the controller cannot serve (a ball joint: no ROS joint state holds
        one); such a robot trains and evaluates all the same.
        """
        problem = self.problem
        try:
            joints = JointMap.from_model(self._compiled)
        except ValueError:
            return None
        return RobotLayout(self.name, self.digest, joints, problem.observation_labels,
                           problem.observation_coordinates, problem.clip_action)

    def _where(self, key: str) -> str:
        return f"{self.path or self.name}: {key}"

    # -- the file's record in a model file --------------------------------------------------

    def save(self, folder: str | os.PathLike) -> Path:
        """Write the robot file and its model files into ``folder``; return the robot file."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        outside = [name for name in self.assets
                   if Path(name).is_absolute() or ".." in Path(name).parts]
        if outside:
            raise RobotFileError(f"robot {self.name} reads files outside its robot file's "
                                 f"folder ({', '.join(outside)}); give its robot file instead")
        for name, data in self.assets.items():
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            (folder / name).write_bytes(data)
        path = folder / f"{self.name}.yaml"
        path.write_text(self.text)
        return path

    def record(self) -> dict[str, Any]:
        """Return what a model file stores of its robot (plain JSON-able values)."""
        record = {"name": self.name, "text": self.text, "digest": self.digest,
                  "assets": {name: data.hex() for name, data in sorted(self.assets.items())}}
        if self.layout is not None:
            record["layout"] = self.layout.to_record()
        return record


def load_robot(path: str | os.PathLike) -> Robot:
    """Read and check a robot file and the model files it names."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else _one_line(exc)
        raise RobotFileError(f"{path}: cannot read robot file ({reason})") from None
    values = _parse(text, str(path))
    source, kind = _model_source(values["model"], f"{path}: model")
    assets: dict[str, bytes] = {}
    if not source.startswith(GYMNASIUM_PREFIX):
        _gather_assets(path.parent, source, assets, f"{path}: model.{kind}")
    robot = Robot(values["name"], text, assets, values, path)
    robot.problem  # compile and bind everything now: errors surface here, not mid-training
    for name, entries in values["objectives"].items():  # (a model file's wait: term_custom)
        for i, entry in enumerate(entries):
            if entry.get("term") == "custom":
                terms.custom_function(entry, f"{path}: objectives.{name}[{i}] (custom)")
    return robot


def robot_from_record(record: dict[str, Any], where: str) -> Robot:
    """Rebuild the robot a model file recorded (:meth:`Robot.record`), checking its digest."""
    try:
        text, digest = record["text"], record["digest"]
        assets = {name: bytes.fromhex(data) for name, data in record.get("assets", {}).items()}
    except (KeyError, TypeError, ValueError):
        raise RobotFileError(f"{where}: the recorded robot is incomplete") from None
    values = _parse(text, where)
    robot = Robot(values["name"], text, assets, values)
    if not robot.has_digest(digest):
        raise RobotFileError(f"{where}: robot {robot.name} compiles to another model here "
                             f"({robot.digest[:12]}) than when it was trained ({digest[:12]}): "
                             "another MuJoCo or gymnasium version?")
    layout = robot.layout.to_record() if robot.layout is not None else None
    if "layout" in record and record["layout"] != layout:
        raise RobotFileError(f"{where}: the recorded layout of robot {robot.name} (its joints "
                             "and observation, which serving reads) is not its robot's")
    return robot


# What the digest leaves out: how the model looks, not how it moves (colours, materials,
# textures, lights, cameras, skins, visual groups) and where its files were, so that a robot
# file given a light, a camera or another colour still serves the models trained on it.
_VISUAL_PREFIXES = ("mat_", "tex_", "light_", "cam_", "skin_", "name_", "nskin", "ntex")
_VISUAL_SUFFIXES = ("_rgba", "_matid")
_VISUAL_NAMES = {"names", "names_map", "paths", "nnames", "nnames_map", "npaths", "nlight", "ncam",
                 "nmat", "signature", "nbuffer",
                 "geom_group", "site_group", "tendon_group", "flex_group", "text_data",
                 "text_adr", "text_size", "ntext", "ntextdata"}
# The names the problem refers to elements by (the rest of the names are left out above).
_NAMED = (mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR,
          mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_SITE)


def model_digest(model: mujoco.MjModel, options: bool = True) -> str:
    """
    Return a SHA-256 of how a compiled model moves: sizes, arrays, options, elements' names.

    Two compiles of the same files agree; a changed gear, mass, range, joint, actuator,
    timestep, gravity or integrator changes it; a colour, a light or a camera does not.  Floats
    are rounded to float32 so that the last bits a CPU's compiler arithmetic may differ in (an
    aarch64 robot against the x86-64 trainer) do not count.  ``options=False`` leaves the
    physics options out, as the digest did before (:meth:`Robot.has_digest`).
    """
    sha = hashlib.sha256()
    if options:
        for name in sorted(dir(model.opt)):
            value = getattr(model.opt, name)
            if isinstance(value, (int, float, np.ndarray)) and not name.startswith("_"):
                array = np.asarray(value)
                array = array.astype(np.float32) if array.dtype.kind == "f" else array
                sha.update(f"opt.{name}:{array.dtype.str}:{array.shape};".encode())
                sha.update(np.ascontiguousarray(array).tobytes())
    for name in sorted(dir(model)):
        if (name.startswith("_") or name in _VISUAL_NAMES or name.startswith(_VISUAL_PREFIXES)
                or name.endswith(_VISUAL_SUFFIXES)):
            continue
        try:
            value = getattr(model, name)
        except Exception:  # (properties that need arguments or are not readable)
            continue
        if isinstance(value, np.ndarray):
            array = value.astype(np.float32) if value.dtype.kind == "f" else value
            sha.update(f"{name}:{array.dtype.str}:{array.shape};".encode())
            sha.update(np.ascontiguousarray(array).tobytes())
        elif isinstance(value, (int, bytes)) and not isinstance(value, bool):
            sha.update(f"{name}={value!r};".encode())
    for kind in _NAMED:
        count = {mujoco.mjtObj.mjOBJ_BODY: model.nbody, mujoco.mjtObj.mjOBJ_JOINT: model.njnt,
                 mujoco.mjtObj.mjOBJ_ACTUATOR: model.nu, mujoco.mjtObj.mjOBJ_GEOM: model.ngeom,
                 mujoco.mjtObj.mjOBJ_SITE: model.nsite}[kind]
        names = [mujoco.mj_id2name(model, kind, i) or "" for i in range(count)]
        sha.update(f"{kind.name}:{','.join(names)};".encode())
    return sha.hexdigest()


# ---------------------------------------------------------------------------------------------
# Parsing and checking.


def _parse(text: str, where: str) -> dict[str, Any]:
    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise RobotFileError(f"{where}: not YAML ({_one_line(exc)})") from None
    if not isinstance(values, dict):
        raise RobotFileError(f"{where}: a robot file is a mapping (name, model, objectives, ...)")
    unknown = sorted(set(values) - TOP_LEVEL)
    if unknown:
        raise RobotFileError(f"{where}: unknown key(s) {', '.join(unknown)}; a robot file has "
                             f"{', '.join(sorted(TOP_LEVEL))}")
    for key in ("name", "model", "objectives", "observation"):
        if key not in values:
            raise RobotFileError(f"{where}: {key} is missing")
    if not (isinstance(values["name"], str) and NAME.match(values["name"])):
        raise RobotFileError(f"{where}: name must be letters, digits, '-', '_' or '.', starting "
                             f"with a letter, not {values['name']!r}")
    objectives = values["objectives"]
    if not (isinstance(objectives, dict) and len(objectives) >= 2 and all(
            isinstance(v, list) and v for v in objectives.values())):
        raise RobotFileError(f"{where}: objectives must map two or more names to lists of "
                             "terms")
    if not (isinstance(values["observation"], list) and values["observation"]):
        raise RobotFileError(f"{where}: observation must be a list of parts")
    _check_section(values, "model", {"mjcf", "urdf", "edits", "actuators", "total_mass",
                                     "floating_base", "floor"}, where)
    _check_section(values, "control", {"frame_skip", "clip_action", "forward_after_step"},
                   where)
    _check_section(values, "episode", {"max_steps", "reset_noise"}, where)
    _check_section(values, "termination", {"healthy", "not_finite"}, where)
    control, episode = values.get("control", {}), values.get("episode", {})
    for section, key, kind in (("control", "frame_skip", "positive"),
                               ("episode", "max_steps", "positive")):
        value = values.get(section, {}).get(key, 1)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise RobotFileError(f"{where}: {section}.{key} must be a positive integer, "
                                 f"not {value!r}")
    noise = episode.get("reset_noise", 0.0)
    if isinstance(noise, bool) or not isinstance(noise, (int, float)) or not 0 <= noise < 1e3:
        raise RobotFileError(f"{where}: episode.reset_noise must be a number >= 0, not {noise!r}")
    if control.get("forward_after_step", "auto") not in ("auto", True, False):
        raise RobotFileError(f"{where}: control.forward_after_step must be auto, true or false")
    if not isinstance(values.get("training", {}), dict):
        raise RobotFileError(f"{where}: training must be a mapping of trainer options")
    return values


def _check_section(values: dict, name: str, allowed: set[str], where: str) -> None:
    section = values.get(name, {})
    if not isinstance(section, dict):
        raise RobotFileError(f"{where}: {name} must be a mapping")
    unknown = sorted(set(section) - allowed)
    if unknown:
        raise RobotFileError(f"{where}: {name}: unknown key(s) {', '.join(unknown)}; it takes "
                             f"{', '.join(sorted(allowed))}")


def _model_source(section: dict, where: str) -> tuple[str, str]:
    kinds = [kind for kind in ("mjcf", "urdf") if kind in section]
    if len(kinds) != 1 or not isinstance(section[kinds[0]], str):
        raise RobotFileError(f"{where}: give one model file, as mjcf: FILE or urdf: FILE")
    return section[kinds[0]], kinds[0]


def _one_line(exc: BaseException) -> str:
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return " ".join(lines[:2])[:300] if lines else type(exc).__name__


def _spec_from_assets(assets: dict[str, bytes], source: str) -> mujoco.MjSpec:
    """
    Parse model file ``source`` of ``assets`` (file name -> bytes) as if they lay on disk.

    MuJoCo's parser reads ``<include>`` files from disk only, not from the assets it is
    given, so the files are written into a temporary folder for the parse (nested as deep as
    a ``../`` name reaches above the model file; an absolute name is not written); the
    compiler then takes meshes and textures from the assets.
    """
    relative = {name: os.path.normpath(name) for name in assets if not os.path.isabs(name)}
    depth = max((_leading_ups(normal) for normal in relative.values()), default=0)
    with tempfile.TemporaryDirectory(prefix="hypermorl-robot-") as folder:
        base = Path(folder, *["model"] * depth)
        for name, normal in relative.items():
            path = base / normal
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(assets[name])
        try:
            spec = mujoco.MjSpec.from_file(str(base / source))
        except ValueError as exc:  # (name the files as the robot file does, not the copies)
            raise ValueError(str(exc).replace(f"{base}{os.sep}", "")) from None
    spec.assets = dict(assets)
    return spec


def _leading_ups(name: str) -> int:
    """Return how many folders ``name`` (normalized) climbs above its start: 2 for ../../x."""
    parts = Path(name).parts
    return next((i for i, part in enumerate(parts) if part != ".."), len(parts))


def _gather_assets(folder: Path, name: str, assets: dict[str, bytes], where: str) -> None:
    """Read a model file and, recursively, the files it includes or loads (meshes, textures)."""
    if name in assets:
        return
    path = folder / name
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RobotFileError(f"{where}: cannot read {path} ({exc.strerror})") from None
    assets[name] = data
    if not name.lower().endswith((".xml", ".urdf", ".mjcf")):
        return
    try:
        root = ElementTree.fromstring(data)
    except ElementTree.ParseError as exc:
        raise RobotFileError(f"{where}: {path} is not XML ({exc})") from None
    compiler = root.find("compiler")
    base = Path(name).parent
    for element in root.iter():
        for attribute in ("file", "filename"):
            reference = element.get(attribute)
            if reference is None or reference.startswith("package://"):
                continue
            folder_key = {"mesh": "meshdir", "texture": "texturedir", "hfield": "meshdir"}
            subdir = ""
            if compiler is not None and element.tag in folder_key:
                subdir = compiler.get(folder_key[element.tag]) or compiler.get("assetdir") or ""
            _gather_assets(folder, str(base / subdir / reference), assets, where)


# ---------------------------------------------------------------------------------------------
# The model: actuators, floors and edits applied to the spec.


def _add_free_joint(spec: mujoco.MjSpec, where: str) -> None:
    bodies = spec.worldbody.bodies
    if len(bodies) != 1:
        raise RobotFileError(f"{where}: floating_base needs one root body, the model has "
                             f"{len(bodies)}")
    bodies[0].add_freejoint(name="root")


def _add_floor(spec: mujoco.MjSpec, params: Any, where: str) -> None:
    params = params if isinstance(params, dict) else {}
    unknown = sorted(set(params) - {"size", "friction"})
    if unknown:
        raise RobotFileError(f"{where}: unknown key(s) {', '.join(unknown)}; it takes size, "
                             "friction")
    size = _numbers(params.get("size", [50.0, 50.0, 0.1]), 3, "size", where)
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=size,
                            friction=[finite_number(params, "friction", where, 1.0), 0.005,
                                      0.0001])


def _numbers(value: Any, count: int, key: str, where: str) -> list[float]:
    """Return ``value`` as ``count`` finite floats, or say where it is not."""
    if not (isinstance(value, list) and len(value) == count):
        raise RobotFileError(f"{where}: {key} must be a list of {count} numbers, not {value!r}")
    return [finite_number({key: v}, key, where) for v in value]


def _add_actuator(spec: mujoco.MjSpec, params: Any, where: str) -> None:
    if not isinstance(params, dict) or "joint" not in params:
        raise RobotFileError(f"{where}: an actuator is joint: NAME with gear and ctrlrange")
    joints = [j.name for j in spec.joints]
    if params["joint"] not in joints:
        raise RobotFileError(f"{where}: the model has no joint {params['joint']!r}; its joints "
                             f"are {', '.join(joints)}")
    unknown = sorted(set(params) - {"joint", "gear", "ctrlrange", "name"})
    if unknown:
        raise RobotFileError(f"{where}: unknown key(s) {', '.join(unknown)}; it takes joint, "
                             "gear, ctrlrange, name")
    ctrlrange = _numbers(params.get("ctrlrange", [-1.0, 1.0]), 2, "ctrlrange", where)
    if not ctrlrange[0] < ctrlrange[1]:
        raise RobotFileError(f"{where}: ctrlrange must be [low, high], not {ctrlrange!r}")
    actuator = spec.add_actuator(name=str(params.get("name", params["joint"])),
                                 target=params["joint"],
                                 trntype=mujoco.mjtTrn.mjTRN_JOINT)
    actuator.gear[0] = finite_number(params, "gear", where, 1.0)
    actuator.ctrlrange = ctrlrange
    actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE


# The elements an edit can select: singular key (one by name) and plural key (a list, or all).
_ELEMENTS = {"joint": "joints", "actuator": "actuators", "geom": "geoms", "body": "bodies",
             "site": "sites"}


def _selected(spec: mujoco.MjSpec, edit: dict, where: str) -> tuple[list, str]:
    keys = [k for k in edit if k in _ELEMENTS or k in _ELEMENTS.values()]
    if len(keys) != 1:
        raise RobotFileError(f"{where}: select one of {', '.join(_ELEMENTS)} (by name) or "
                             f"{', '.join(_ELEMENTS.values())} (a list, all; joints: actuated)")
    key = keys[0]
    plural = _ELEMENTS.get(key, key)
    every = list(getattr(spec, plural))
    by_name = {element.name: element for element in every if element.name}
    if plural == "actuators":  # an unnamed actuator goes by the joint it drives
        by_name.update({a.target: a for a in every if not a.name and a.target not in by_name})
    value = edit[key]
    if key in _ELEMENTS:
        names = [value]
    elif value == "all":
        return every, key
    elif value == "actuated" and key == "joints":
        return [spec.joint(actuator.target) for actuator in spec.actuators], key
    elif isinstance(value, list):
        names = value
    else:
        raise RobotFileError(f"{where}: {key} must be a list of names or all")
    missing = [name for name in names if name not in by_name]
    if missing:
        singular = {v: k for k, v in _ELEMENTS.items()}[plural]
        raise RobotFileError(f"{where}: the model has no {singular} "
                             f"{', '.join(map(repr, missing))}; it has "
                             f"{', '.join(by_name) or 'none with names'}")
    return [by_name[name] for name in names], key


def _apply_edit(spec: mujoco.MjSpec, edit: Any, where: str) -> None:
    """``set`` attributes of the selected elements, or ``rename`` one (actuators follow)."""
    if not isinstance(edit, dict):
        raise RobotFileError(f"{where}: an edit is a mapping (joint: NAME, set: {{...}})")
    elements, key = _selected(spec, edit, where)
    unknown = sorted(set(edit) - {key, "set", "rename"})
    if unknown:
        raise RobotFileError(f"{where}: unknown key(s) {', '.join(unknown)}; an edit takes "
                             "set or rename")
    if "rename" in edit:
        if key not in _ELEMENTS:
            raise RobotFileError(f"{where}: rename one element (joint: NAME, rename: NEW)")
        old, new = elements[0].name, str(edit["rename"])
        elements[0].name = new
        if key == "joint":
            for actuator in spec.actuators:
                if actuator.target == old:
                    actuator.target = new
    changes = edit.get("set", {})
    if not isinstance(changes, dict):
        raise RobotFileError(f"{where}: set must map attributes to values")
    for element in elements:
        for attribute, value in changes.items():
            _assign(element, attribute, value, f"{where}: {attribute}")


def _assign(element: Any, attribute: str, value: Any, where: str) -> None:
    """
    Set one MjSpec attribute from YAML.

    A number sets the first component of a vector attribute (``gear``, ``damping``,
    ``friction``), a list the whole vector; ``limited``-style attributes take true, false or
    auto.
    """
    if attribute.startswith("_") or not hasattr(element, attribute):
        raise RobotFileError(f"{where}: {type(element).__name__} has no attribute {attribute!r}")
    current = getattr(element, attribute)
    try:
        if isinstance(current, np.ndarray):
            array = current.copy()
            if isinstance(value, list):
                if len(value) != len(array):
                    raise RobotFileError(f"{where}: needs {len(array)} values, not {len(value)}")
                array[:] = value
            else:
                array[0] = value
            setattr(element, attribute, array)
        elif hasattr(type(current), "__members__"):  # a MuJoCo enum
            word = {True: "TRUE", False: "FALSE"}.get(value, str(value).upper())
            members = {name.rsplit("_", 1)[-1]: member
                       for name, member in type(current).__members__.items()}
            if word not in members:
                raise RobotFileError(f"{where}: one of {', '.join(members).lower()}, "
                                     f"not {value!r}")
            setattr(element, attribute, members[word])
        elif isinstance(current, bool):
            setattr(element, attribute, bool(value))
        elif isinstance(current, (int, float)):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise RobotFileError(f"{where}: must be a number, not {value!r}")
            setattr(element, attribute, type(current)(value))
        else:
            setattr(element, attribute, value)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, RobotFileError):
            raise
        raise RobotFileError(f"{where}: cannot set {value!r} ({_one_line(exc)})") from None


# ---------------------------------------------------------------------------------------------
# Observation parts and objective terms by name.


def _observation_part(model: mujoco.MjModel, item: Any, where: str) -> terms.Part:
    if isinstance(item, str):
        name, params = item, {}
    elif isinstance(item, dict) and len(item) == 1:
        name, params = next(iter(item.items()))
        params = params if params is not None else {}
    else:
        raise RobotFileError(f"{where}: a part is a name (cinert) or name: {{options}}")
    if name not in terms.OBSERVATION_PARTS:
        raise RobotFileError(f"{where}: unknown observation part {name!r}; the parts are "
                             f"{', '.join(terms.OBSERVATION_PARTS)}")
    if not isinstance(params, dict):
        raise RobotFileError(f"{where}: the options of {name} must be a mapping")
    return terms.OBSERVATION_PARTS[name](model, params, f"{where} ({name})")


def _term(model: mujoco.MjModel, entry: Any, where: str, tracked: terms.Tracked) -> terms.Term:
    if not isinstance(entry, dict) or "term" not in entry:
        raise RobotFileError(f"{where}: a term is a mapping with term: NAME")
    name = entry["term"]
    if name not in terms.OBJECTIVE_TERMS:
        raise RobotFileError(f"{where}: unknown term {name!r}; the library has "
                             f"{', '.join(terms.OBJECTIVE_TERMS)}")
    return terms.OBJECTIVE_TERMS[name](model, entry, f"{where} ({name})", tracked)
