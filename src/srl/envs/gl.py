"""Choose the OpenGL backend before anything imports MuJoCo.

MuJoCo reads ``MUJOCO_GL`` once, at import. Headless machines need EGL (Mesa's llvmpipe on a CPU box,
the driver's EGL on a GPU box); ``glfw``, MuJoCo's default, needs a display. A value the user set wins.
"""

import os
import sys


def ensure_gl_backend():
    if "mujoco" in sys.modules:
        return os.environ.get("MUJOCO_GL", "glfw")
    backend = os.environ.setdefault("MUJOCO_GL", "egl")
    if backend in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend
