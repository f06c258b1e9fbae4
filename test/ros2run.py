"""
What ``ros2 run <pkg> <exe>`` does (ros2cli's ros2run, Jazzy), for machines without ros2cli.

1. the package prefix from the ament index (``AMENT_PREFIX_PATH``);
2. every executable file named ``<exe>`` under ``<prefix>/lib/<pkg>`` (hidden dirs skipped);
3. exactly one must match.
"""

from __future__ import annotations

import os

from ament_index_python.packages import PackageNotFoundError, get_package_prefix


def resolve(package: str, executable: str) -> str:
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise LookupError(f"Package '{package}' not found") from None
    matches = []
    for dirpath, dirnames, filenames in os.walk(os.path.join(prefix, "lib", package)):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for name in filenames:
            path = os.path.join(dirpath, name)
            if name == executable and os.access(path, os.X_OK):
                matches.append(path)
    if not matches:
        raise LookupError("No executable found")
    if len(matches) > 1:
        raise LookupError("Multiple executables found")
    return matches[0]
