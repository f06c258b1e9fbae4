"""
A preference-conditioned policy as one ONNX graph: (observation, preference) in, action out.

The graph holds everything the controller does between a joint state's observation vector and
the effort command: the observation normalization with the model's statistics (clipped to ±10),
the preference normalized to sum 1, the hypernet θ(ω) = f_μ(ω)·W + b, the actor of θ(ω) (two
tanh layers and the linear mean) and the clamp to the actuators' control ranges where the robot
file clamps.  So a stack that runs ONNX (onnxruntime in a ros2_control controller, Isaac ROS,
rl_sar) serves the whole Pareto set from one file, the preference an input like any other.
With ``preference`` given, θ(ω) of that one preference is computed here (the same bits as the
controller's) and baked in, for stacks that feed a policy its observation only.

The model's metadata (``metadata_props``) says how to use it: the robot, the observation's
layout entry by entry (``observation_labels``), the joints the actions drive in order, the
control period and the action range.  Built with ``onnx``'s graph helpers from the model
file's numpy weights: no torch.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hypermorl_ros.core.model_file import HyperMORLModel, atomic_write_bytes
from hypermorl_ros.core.normalization import EPSILON, OBS_CLIP
from hypermorl_ros.core.preferences import validate_preference
from hypermorl_ros.envs.problems import Problem
from hypermorl_ros.core.robot_layout import JointMap

DTYPES = ("float32", "float64")
OPSET = 17


class _Graph:
    """A growing list of nodes and constants, with fresh names."""

    def __init__(self, dtype: str):
        import onnx

        self.onnx, self.dtype = onnx, np.dtype(dtype)
        self.nodes: list = []
        self.constants: list = []
        self._count = 0

    def name(self, stem: str) -> str:
        self._count += 1
        return f"{stem}_{self._count}"

    def constant(self, stem: str, values: np.ndarray, dtype=None) -> str:
        name = self.name(stem)
        array = np.asarray(values, dtype=dtype or self.dtype)
        self.constants.append(self.onnx.numpy_helper.from_array(array, name))
        return name

    def op(self, op_type: str, *inputs: str, stem: str | None = None, **attributes) -> str:
        out = self.name(stem or op_type.lower())
        self.nodes.append(self.onnx.helper.make_node(op_type, list(inputs), [out], **attributes))
        return out

    def linear(self, x: str, weight: np.ndarray, bias: np.ndarray, stem: str) -> str:
        """``x @ weightᵀ + bias`` for one weight shared by every row."""
        w = self.constant(f"{stem}_weight_t", weight.T)
        return self.op("Add", self.op("MatMul", x, w), self.constant(f"{stem}_bias", bias))


def build_onnx(model: HyperMORLModel, problem: Problem, dtype: str = "float32",
               preference: list[float] | None = None):
    """Return the ONNX ``ModelProto`` of ``model`` (see the module); ``preference`` bakes one."""
    import onnx

    if dtype not in DTYPES:
        raise ValueError(f"dtype must be one of {', '.join(DTYPES)}, not {dtype!r}")
    graph, layout = _Graph(dtype), model.layout
    elem = onnx.helper.np_dtype_to_tensor_dtype(graph.dtype)
    inputs = [onnx.helper.make_tensor_value_info("observation", elem, ["batch", layout.obs_dim])]

    # Normalization: clip((o - mean) / sqrt(var + 1e-8), -10, 10), as the controller.
    std = np.sqrt(model.obs_var + EPSILON)
    x = graph.op("Div", graph.op("Sub", "observation", graph.constant("obs_mean", model.obs_mean)),
                 graph.constant("obs_std", std))
    x = graph.op("Min", graph.op("Max", x, graph.constant("lo", -OBS_CLIP)),
                 graph.constant("hi", OBS_CLIP), stem="normalized")

    names = [f"actor.{i}" for i in range(len(layout.hidden))] + ["actor.mean"]
    if preference is not None:
        omega = validate_preference(preference, layout.obj_dim)
        params = layout.split(model.generate(omega))
        for i, name in enumerate(names):
            x = graph.linear(x, params[f"{name}.weight"], params[f"{name}.bias"], name)
            if i < len(names) - 1:
                x = graph.op("Tanh", x)
    else:
        inputs.append(onnx.helper.make_tensor_value_info("preference", elem,
                                                         ["batch", layout.obj_dim]))
        theta = _theta(graph, model)
        x = _actor_of_theta(graph, layout, theta, x, names)

    if problem.clip_action:  # as the env and the controller clamp (not Humanoid: the actuator)
        joints = JointMap.from_model(problem.build_model())
        x = graph.op("Min", graph.op("Max", x, graph.constant("ctrl_low", joints.ctrl_low)),
                     graph.constant("ctrl_high", joints.ctrl_high))
    graph.nodes.append(onnx.helper.make_node("Identity", [x], ["action"]))
    outputs = [onnx.helper.make_tensor_value_info("action", elem, ["batch", layout.act_dim])]
    proto = onnx.helper.make_model(
        onnx.helper.make_graph(graph.nodes, "hypermorl_policy", inputs, outputs,
                               graph.constants),
        opset_imports=[onnx.helper.make_opsetid("", OPSET)], producer_name="hypermorl_ros")
    onnx.helper.set_model_props(proto, metadata(model, problem, dtype, preference))
    onnx.checker.check_model(proto)
    return proto


def _theta(graph: _Graph, model: HyperMORLModel) -> str:
    """θ(ω) of the ``preference`` input, normalized to sum 1: ``(batch, n)``."""
    total = graph.op("ReduceSum", "preference", graph.constant("axis", [1], np.int64),
                     keepdims=1)
    x = graph.op("Div", "preference", total, stem="omega")
    layers = model.hypernet.layers
    for i, (weight, bias) in enumerate(layers):
        x = graph.linear(x, weight, bias, f"pref_mlp_{i}")
        if i < len(layers) - 1:
            x = graph.op("Relu", x)
    return graph.op("Add", graph.op("MatMul", x, graph.constant("W", model.hypernet.W)),
                    graph.constant("b", model.hypernet.b), stem="theta")


def _actor_of_theta(graph: _Graph, layout, theta: str, x: str, names: list[str]) -> str:
    """Run each row's own generated actor on that row's normalized observation."""
    offsets, start = {}, 0
    for (name, shape), size in zip(layout.entries, layout.sizes):
        offsets[name] = (start, start + size, shape)
        start += size

    def piece(name: str) -> tuple[str, tuple[int, ...]]:
        begin, end, shape = offsets[name]
        sliced = graph.op("Slice", theta, graph.constant("start", [begin], np.int64),
                          graph.constant("end", [end], np.int64),
                          graph.constant("axis", [1], np.int64))
        return sliced, shape

    for i, name in enumerate(names):
        weight, (rows, cols) = piece(f"{name}.weight")
        bias, _ = piece(f"{name}.bias")
        w = graph.op("Reshape", weight, graph.constant("shape", [-1, rows, cols], np.int64))
        column = graph.op("Reshape", x, graph.constant("shape", [-1, cols, 1], np.int64))
        product = graph.op("Reshape", graph.op("MatMul", w, column),
                           graph.constant("shape", [-1, rows], np.int64))
        x = graph.op("Add", product, bias)
        if i < len(names) - 1:
            x = graph.op("Tanh", x)
    return x


def metadata(model: HyperMORLModel, problem: Problem, dtype: str,
             preference: list[float] | None) -> dict[str, str]:
    """Return what a consumer of the graph needs to know, as ONNX properties (strings)."""
    joints = JointMap.from_model(problem.build_model())
    robot = problem.robot
    values = {
        "hypermorl_ros.robot": robot.name,
        "hypermorl_ros.robot_digest": robot.digest,
        "hypermorl_ros.objective_names": json.dumps(list(model.objective_names)),
        "hypermorl_ros.inputs": ("observation" if preference is not None
                                 else "observation, preference"),
        "hypermorl_ros.preference": json.dumps(None if preference is None else [
            float(w) for w in validate_preference(preference, model.obj_dim)]),
        "hypermorl_ros.observation_labels": json.dumps(list(problem.observation_labels)),
        "hypermorl_ros.observation_parts": json.dumps(robot.values["observation"]),
        "hypermorl_ros.joint_state_names": json.dumps(list(joints.names)),
        "hypermorl_ros.action_joints": json.dumps(list(joints.command_joints)),
        "hypermorl_ros.action_gear": json.dumps(joints.gear.tolist()),
        "hypermorl_ros.action_low": json.dumps(joints.ctrl_low.tolist()),
        "hypermorl_ros.action_high": json.dumps(joints.ctrl_high.tolist()),
        "hypermorl_ros.action_clipped": json.dumps(bool(problem.clip_action)),
        "hypermorl_ros.control_period_s": repr(float(problem.build_model().opt.timestep
                                                     * problem.frame_skip)),
        "hypermorl_ros.dtype": dtype,
        "hypermorl_ros.model_source": model.source,
    }
    return values


def export_onnx(model: HyperMORLModel, problem: Problem, out: str | Path,
                dtype: str = "float32", preference: list[float] | None = None) -> Path:
    """Write the graph to ``out`` (atomically) and return the path."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out, build_onnx(model, problem, dtype, preference).SerializeToString())
    return out
