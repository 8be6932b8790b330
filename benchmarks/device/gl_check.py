"""Can this interpreter render what the benchmark renders? One JSON line: versions, the GL renderer, the time
per 84x84 walker_walk frame, and a hash of the first frames.

    MUJOCO_GL=egl python benchmarks/device/gl_check.py [--frames N]

run.sh calls it before the stages (on the GPU the renderer must be the NVIDIA driver's, not Mesa's);
tests/test_device_kit.py compares the hash under the slim dm_control wheel, and under Python 3.12 with
numpy 2.5, with the project's own install: the same pixels, or the kit is wrong.
"""

import argparse
import hashlib
import json
import os
import platform
import sys
import time
from importlib import metadata
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "src"))  # the checkout's srl, installed or not

from srl.envs.gl import ensure_gl_backend  # noqa: E402

ensure_gl_backend()

import numpy as np  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20, help="agent steps rendered (action repeat 2)")
    args = parser.parse_args(argv)

    from OpenGL import GL

    from srl.envs.dmc import DMCEnv

    env = DMCEnv("walker_walk", seed=0)
    frames = [env.reset()[0]]
    actions = np.random.default_rng(0).uniform(-1, 1, (args.frames, *env.action_space.shape)).astype(np.float32)
    started = time.perf_counter()
    for action in actions:
        frames.append(env.step(action)[0])
    seconds = time.perf_counter() - started
    with env._env.physics.contexts.gl.make_current() as context:
        vendor, renderer = context.call(lambda: (GL.glGetString(GL.GL_VENDOR), GL.glGetString(GL.GL_RENDERER)))
    env.close()
    print(json.dumps({
        "python": platform.python_version(), "numpy": np.__version__, "mujoco": metadata.version("mujoco"),
        "dm_control": metadata.version("dm_control"), "dm_control_path": str(Path(sys.modules["dm_control"].__file__).parent),
        "MUJOCO_GL": os.environ.get("MUJOCO_GL"), "gl_vendor": vendor.decode(), "gl_renderer": renderer.decode(),
        "ms_per_step": seconds / args.frames * 1e3, "frame_shape": list(frames[0].shape),
        "frames_sha256": hashlib.sha256(np.stack(frames).tobytes()).hexdigest(),
    }))


if __name__ == "__main__":
    main()
