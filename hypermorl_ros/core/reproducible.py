"""
Float64 arithmetic whose bits do not depend on the CPU it runs on.

Why this exists: a shipped model's evaluation must give the same objective vectors on every
machine, and the ROS controller must act exactly as the evaluation scored.  torch picks its
float64 kernels by the CPU's instruction set: matrix products through MKL's dgemm, and even
``tanh``, ``exp`` and ``sqrt`` through MKL's vector maths (measured: each changes its last bits
under ``MKL_ENABLE_INSTRUCTIONS=AVX2`` on an AVX-512 CPU).  The fast gaits are chaotic, so a
last-bit difference grows into a different episode: a HalfCheetah model's HV differed by
1.6e-5 between an AMD EPYC and an Intel Xeon.

So everything that scores or serves a policy (θ(ω) generation, the deterministic action, and
the dot products in the objectives and in EU, which BLAS would round by the CPU) is computed
here with numpy, from operations IEEE 754 rounds exactly (``+``, ``*``, ``max``) in a fixed
order, and numpy's own ``tanh``, which gives the same bits on every x86-64-v3 CPU (AVX2 with
FMA: Intel since Haswell, AMD since Zen; its AVX-512 kernel was measured equal to the AVX2
one).  A dot product is a fixed pairwise tree of exact additions, so a row's result never
depends on how many rows are computed with it.  Training keeps torch's fast kernels: only
scores and served actions need to be reproducible.
"""

from __future__ import annotations

import platform
from functools import lru_cache

import numpy as np


def fixed_order_sum(terms: np.ndarray) -> np.ndarray:
    """Sum over axis 0 by a pairwise tree fixed by the length alone (``terms`` is overwritten)."""
    n = terms.shape[0]
    while n > 1:
        half = n // 2
        terms[:half] += terms[n - half:n]  # for odd n the middle term waits one round
        n -= half
    return terms[0]


def linear(x: np.ndarray, weight_t: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """
    ``x @ weight_t + bias`` for ``x`` of shape ``(P, K)``, reproducibly.

    ``weight_t`` is ``(K, N)`` (one weight for every row) or ``(K, P, N)`` (a weight per row,
    as for the policies of P preferences); ``bias`` broadcasts to ``(P, N)``.
    """
    w = weight_t[:, None, :] if weight_t.ndim == 2 else weight_t
    return fixed_order_sum(x.T[:, :, None] * w) + bias


def tanh(x: np.ndarray) -> np.ndarray:
    return np.tanh(x)


def relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)


@lru_cache(maxsize=1)
def platform_record() -> dict[str, str]:
    """
    Return what a result's bits could depend on: the CPU, the instruction set in use, the versions.

    Recorded in every evaluation report, so a result can be traced to the machine behind it.
    torch's kernels are recorded where the process has torch loaded (training); scoring and
    serving do not use it.
    """
    import sys
    from importlib.metadata import version

    record = {
        "cpu": _cpu_model(),
        "machine": platform.machine(),
        "numpy_simd": _numpy_simd(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "mujoco": version("mujoco"),  # (the package's metadata: core imports no MuJoCo)
    }
    torch = sys.modules.get("torch")
    if torch is not None:
        record.update({"torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
                       "mkl": _mkl_version(torch), "torch": str(torch.__version__)})
    return record


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _numpy_simd() -> str:
    """Return numpy's highest dispatched x86 feature group in use (e.g. X86_V4 = AVX-512)."""
    from numpy._core._multiarray_umath import __cpu_features__ as features

    groups = [name for name in ("X86_V2", "X86_V3", "X86_V4") if features.get(name)]
    return groups[-1] if groups else "baseline"


def _mkl_version(torch) -> str:
    if not torch.backends.mkl.is_available():
        return "none"
    for line in torch.__config__.show().splitlines():
        if "Math Kernel Library" in line:
            return line.split("Version", 1)[-1].strip(" :").split("-")[0]
    return "unknown"
