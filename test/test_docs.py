"""
The docs site builds, strictly, and its generated pages match what they describe.

``mkdocs build --strict`` fails on a broken link, a missing page or a missing snippet;
``docs/generate.py --check`` fails when a generated page (the CLI reference, the node
parameter tables, the results table, the benchmark figures) no longer matches its source.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from paths import BIN, ROOT


def test_generated_pages_are_up_to_date() -> None:
    done = subprocess.run([sys.executable, str(ROOT / "docs" / "generate.py"), "--check"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr


def test_the_site_builds_strictly(tmp_path: Path) -> None:
    if not (BIN / "mkdocs").exists():
        pytest.skip("mkdocs is not installed (pip install 'hypermorl_ros[test]')")
    done = subprocess.run([str(BIN / "mkdocs"), "build", "--strict", "-d", str(tmp_path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert done.returncode == 0, done.stdout + done.stderr
    assert (tmp_path / "index.html").is_file()
    assert (tmp_path / "reference" / "cli" / "index.html").is_file()


def test_the_readme_is_short_and_links_into_the_docs() -> None:
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) < 200
    for line in readme.splitlines():
        for target in [part.split(")")[0] for part in line.split("](")[1:]]:
            if target.startswith(("http", "#")):
                continue
            path = ROOT / target.split("#")[0]
            assert path.exists(), f"README links {target}, which does not exist"
