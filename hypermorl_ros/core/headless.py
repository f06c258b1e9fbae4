"""
Imported by ``cli`` and ``ros`` first, so every entry point: no process of ours draws itself.

MuJoCo sets up an OpenGL context when it is first imported unless ``MUJOCO_GL`` says not to:
with GLFW installed that import starts a Python child per GLFW library found, to ask its
version (60 ms of a node's start, and a child that Ctrl-C can catch mid-answer: it then
prints a ``BrokenPipeError`` traceback into the tool's one-line exit).  A robot's computer may
have no display at all.  Pictures are drawn in child processes that name their backend
(:mod:`hypermorl_ros.envs.rendering`).  A value the user set wins.  (A module of its own so
that it runs before any import of MuJoCo.)
"""

import os

os.environ.setdefault("MUJOCO_GL", "disable")
