"""
Where the read-only reference data lives, and a pytest skip when it is absent.

The data (``../shared/reference`` next to the repository) exists on the developers' machines and
in CI, never on a user's machine, and is never copied into the project.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REFERENCE = Path(os.environ.get(
    "HYPERMORL_REFERENCE", Path(__file__).resolve().parents[1].parent / "shared" / "reference"))


def reference_path(*parts: str) -> Path:
    """Return the path of a reference file, skipping the calling test when it is missing."""
    path = REFERENCE.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"reference data not found at {path} (only on the project's own machines)")
    return path
