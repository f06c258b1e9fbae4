"""
Full ``ros2msg`` message definitions and RIHS01 type hashes, as rosbag2 writes them to MCAP.

A definition is the type's ``.msg`` text followed, for every type it uses (recursively), by a
line of 80 ``=``, ``MSG: pkg/Type`` and that type's text.  The texts and hashes come from the
installed message packages' share folders (``share/<pkg>/msg/<Type>.msg`` and ``.json``).
"""

from __future__ import annotations

import functools
import json
import re
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

_BUILTINS = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
             "int32", "uint32", "int64", "uint64", "string", "wstring"}
_SEPARATOR = "=" * 80


def _msg_path(package: str, name: str, suffix: str) -> Path:
    try:
        share = get_package_share_directory(package)
    except (EnvironmentError, LookupError) as exc:  # no AMENT_PREFIX_PATH, or not installed there
        raise ValueError(f"cannot find {package}'s message definitions ({exc}); set "
                         "AMENT_PREFIX_PATH to the install prefix (the venv root for pip "
                         "installs) or source its setup script") from exc
    return Path(share) / "msg" / f"{name}{suffix}"


def _split(type_name: str) -> tuple[str, str]:
    """``sensor_msgs/msg/JointState`` or ``sensor_msgs/JointState`` -> (package, name)."""
    parts = type_name.split("/")
    return parts[0], parts[-1]


def _dependencies(package: str, text: str) -> list[str]:
    found = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line.split()[0:2][-1]:
            continue
        field_type = re.sub(r"\[.*\]$", "", line.split()[0])
        field_type = re.sub(r"<=\d+$", "", field_type)
        if field_type in _BUILTINS:
            continue
        found.append(field_type if "/" in field_type else f"{package}/{field_type}")
    return found


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    package, name = _split(type_name)
    text = _msg_path(package, name, ".msg").read_text()
    seen: list[str] = []

    def visit(pkg: str, body: str) -> None:
        for dep in _dependencies(pkg, body):
            dep_pkg, dep_name = _split(dep)
            key = f"{dep_pkg}/{dep_name}"
            if key not in seen:
                seen.append(key)
                visit(dep_pkg, _msg_path(dep_pkg, dep_name, ".msg").read_text())

    visit(package, text)
    parts = [text.rstrip("\n")]
    for key in seen:
        dep_pkg, dep_name = _split(key)
        parts += [_SEPARATOR, f"MSG: {key}",
                  _msg_path(dep_pkg, dep_name, ".msg").read_text().rstrip("\n")]
    return "\n".join(parts) + "\n"


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    package, name = _split(type_name)
    description = json.loads(_msg_path(package, name, ".json").read_text())
    full = f"{package}/msg/{name}"
    for entry in description["type_hashes"]:
        if entry["type_name"] == full:
            return entry["hash_string"]
    raise KeyError(f"no type hash for {full}")


def type_name_of(message_class) -> str:
    """``sensor_msgs.msg.JointState`` -> ``sensor_msgs/msg/JointState``."""
    module = message_class.__module__.split(".")
    return f"{module[0]}/msg/{message_class.__name__}"


def message_class(type_name: str):
    """Return the rclpy message class of ``pkg/msg/Type``."""
    import importlib

    package, name = _split(type_name)
    return getattr(importlib.import_module(f"{package}.msg"), name)
