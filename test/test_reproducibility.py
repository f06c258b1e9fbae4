"""
Evaluation gives the same bits whichever instruction set the CPU's libraries pick.

The shipped models are scored on one machine and checked on others (AMD and Intel, AVX2 and
AVX-512).  torch's float64 kernels (MKL's dgemm and vector maths) and numpy's BLAS (OpenBLAS's
dot) pick their code path by the CPU, so scoring goes through ``hypermorl_ros.core.reproducible``
instead.  Here each library's own switch forces the code path another CPU would take, in a
fresh process, and a chaotic HalfCheetah evaluation must not change by one bit, while torch's
own tanh or numpy's ``np.dot`` does change under the same switch (so the switch is real).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from hypermorl_ros.shipped import shipped_model_path
from platform_bits import EXACT_BITS, REASON

PROBE = r"""
import hashlib, json
import numpy as np, torch
from hypermorl_ros.core.preferences import evaluation_preferences
from hypermorl_ros.evaluation.evaluate import evaluate_thetas
from hypermorl_ros.core.model_file import HyperMORLModel
model = HyperMORLModel.load({path!r})
prefs = evaluation_preferences(2, 200)[::10]  # 20 preferences across the front
result = evaluate_thetas(model.env_id, model.layout, model.generate(prefs), model.obs_mean,
                         model.obs_var, workers=1)
x = torch.linspace(-5, 5, 100_003, dtype=torch.float64)
rows = np.sin(np.arange(120_000.0)).reshape(-1, 6)
digest = lambda a: hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()
print(json.dumps({{"objectives": digest(result.objectives), "torch_tanh": digest(torch.tanh(x)),
                  "blas_dot": digest([np.dot(row, row) for row in rows])}}))
"""


def _numpy_has_avx512() -> bool:
    from numpy._core._multiarray_umath import __cpu_features__
    return bool(__cpu_features__.get("X86_V4"))


SWITCHES = {
    "mkl-avx2": {"MKL_ENABLE_INSTRUCTIONS": "AVX2"},
    "mkl-sse4.2": {"MKL_ENABLE_INSTRUCTIONS": "SSE4_2"},
    "mkl-cnr": {"MKL_CBWR": "COMPATIBLE"},
    "aten-default": {"ATEN_CPU_CAPABILITY": "default"},
    # numpy's OpenBLAS with its SSE kernels, which every x86-64 CPU can run.
    "openblas-sse3": {"OPENBLAS_CORETYPE": "Prescott"},
}
if _numpy_has_avx512():  # numpy's AVX2 kernels, as on a CPU without AVX-512
    SWITCHES["numpy-avx2"] = {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"}


def _probe(path, extra: dict[str, str]) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in {"MKL_ENABLE_INSTRUCTIONS", "MKL_CBWR", "ATEN_CPU_CAPABILITY",
                        "NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE"}}
    out = subprocess.run([sys.executable, "-c", PROBE.format(path=str(path))],
                         env={**env, **extra},
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not EXACT_BITS, reason=REASON)
@pytest.mark.slow
def test_evaluation_bits_do_not_depend_on_the_instruction_set() -> None:
    path = shipped_model_path("MO-HalfCheetah-v2")
    if path is None:
        pytest.skip("the MO-HalfCheetah-v2 model is not installed")
    reference = _probe(path, {})
    changed: dict[str, list[str]] = {"torch_tanh": [], "blas_dot": []}
    for name, extra in SWITCHES.items():
        probe = _probe(path, extra)
        assert probe["objectives"] == reference["objectives"], f"{name} changed the evaluation"
        for kernel, names in changed.items():
            if probe[kernel] != reference[kernel]:
                names.append(name)
    print("changed under the switches:", changed)
    # The switches do reach torch's and numpy's kernels in these processes: the evaluation is
    # immune, not untested.  (Which of torch's do depends on the CPU: on an AMD EPYC, MKL's
    # switches change nothing, ATen's does.)
    assert changed["torch_tanh"] and "openblas-sse3" in changed["blas_dot"], changed
