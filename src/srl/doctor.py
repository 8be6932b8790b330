"""``srl doctor``: can this machine render each installed suite? Which GL backend, which versions?"""

import os
import time

import numpy as np

from srl.envs.gl import ensure_gl_backend
from srl.train.runinfo import package_versions

SUITE_PROBES = {
    # suite: (module to import, what to install, how to render one frame)
    "dmc": ("dm_control", "pip install -e '.[dmc]'", "_render_dmc"),
}


def _render_dmc():
    from srl.envs.dmc import DMCEnv

    env = DMCEnv("walker_walk", seed=0)
    frame, _ = env.reset()
    env.close()
    return frame


def doctor():
    backend = ensure_gl_backend()
    versions = package_versions()
    print(f"MUJOCO_GL={backend}")
    for name in ("torch", "numpy", "mujoco", "dm_control", "gymnasium", "metaworld", "gymnasium-robotics"):
        print(f"  {name:<20} {versions.get(name, 'not installed')}")
    import torch

    print(f"  {'cuda':<20} {torch.cuda.get_device_name(0) if torch.cuda.is_available() else 'not available'}")
    failures = 0
    for suite, (module, install, probe) in SUITE_PROBES.items():
        try:
            __import__(module)
        except ImportError:
            print(f"{suite}: not installed; {install} adds it")
            continue
        started = time.perf_counter()
        try:
            frame = globals()[probe]()
        except Exception as error:  # any GL failure surfaces here, with the library's own words
            failures += 1
            print(f"{suite}: cannot render with MUJOCO_GL={backend} ({type(error).__name__}: "
                  f"{str(error).splitlines()[0] if str(error) else ''}); on Debian/Ubuntu "
                  "'apt-get install libegl1 libgl1-mesa-dri' gives EGL, or 'apt-get install libosmesa6' "
                  "and MUJOCO_GL=osmesa")
            continue
        ok = frame.dtype == np.uint8 and frame.shape == (3, 84, 84) and frame.std() > 0
        print(f"{suite}: rendered a {'x'.join(map(str, frame.shape))} {frame.dtype} frame in "
              f"{time.perf_counter() - started:.2f} s" + ("" if ok else " but it looks blank"))
        failures += not ok
    renderer = os.environ.get("MUJOCO_GL")
    print(f"GL backend in use: {renderer}")
    return 1 if failures else 0
