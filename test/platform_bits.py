"""
Where the project's bit-for-bit guarantees hold, and the tolerance the tests use elsewhere.

Scoring and serving compute with CPU-independent arithmetic (``core/reproducible.py``), shown
to give the same bits on every x86-64 CPU with AVX2 and FMA (numpy's ``X86_V3``; AVX-512 was
measured equal).  The shipped results and the recorded trajectories were made on such CPUs,
and the tests there compare with them exactly.  On another CPU (an aarch64 robot's computer)
MuJoCo's and numpy's last bits may differ, and a chaotic gait turns a last-bit difference into
another episode: the tests there compare what survives that, within stated tolerances, instead
of failing (``docs/design/reproducibility.md`` says what is guaranteed where).
"""

from __future__ import annotations

import platform

from hypermorl_ros.core.reproducible import platform_record

EXACT_BITS = (platform.machine() in ("x86_64", "AMD64")
              and platform_record()["numpy_simd"] in ("X86_V3", "X86_V4"))
REASON = f"bit-for-bit results hold on x86-64 with AVX2/FMA, not on {platform.machine()}"
# Off x86-64: a re-evaluated front's HV against the published one.  MuJoCo versions, whose
# numbers differ in the same way, move the benchmark's HVs by 0.4-4.2 % (the spec's
# re-evaluation of the authors' checkpoints), so 5 %.
HV_TOLERANCE = 0.05
