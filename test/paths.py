"""Where the tests find the repository and the package's installed tools."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]    # the repository
BIN = Path(sys.executable).parent             # the venv's console scripts (hypermorl-*)
EXAMPLES = ROOT / "examples"                  # the example robots
