"""What a distracting background costs: agent steps per second with and without one, side by side.

    python benchmarks/bench_background.py [--task dmc/walker_walk] [--steps 200] [--repeats 5]

A background needs a segmentation render on top of the picture, one more render per observation, plus the
frame's making (``shapes``, ``noise``) and the compositing. Each rendering setting (default, and
``fast_render=true msaa=false``) runs with ``background=none``, ``shapes`` and ``noise``, the envs in
alternation with random actions and the best round of each kept (``bench_env.race``), so a busy neighbour
moves all of them alike. One agent step renders one observation, so steps/s is observations/s.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco (srl.envs.gl does the same)

from bench_env import arguments, race  # noqa: E402

from srl.config import load_config  # noqa: E402
from srl.envs import make_env  # noqa: E402

RENDERING = {"default": [], "fast_render, msaa=False": ["fast_render=true", "msaa=false"]}
BACKGROUNDS = ("none", "shapes", "noise")


def main():
    args = arguments(__doc__, "a dmc task, suite/name")

    envs = {(rendering, kind): make_env(load_config([f"task={args.task}", f"background={kind}", *overrides]), seed=0)
            for rendering, overrides in RENDERING.items() for kind in BACKGROUNDS}
    best = race(envs, args.steps, args.repeats)

    print(f"{args.task}, action repeat 2, 84x84, MUJOCO_GL={os.environ.get('MUJOCO_GL')}, best of {args.repeats} "
          f"rounds of {args.steps} steps; steps/s")
    print(f"{'rendering':<26}" + "".join(f"{kind:>10}" for kind in BACKGROUNDS)
          + "".join(f"{kind + '/none':>13}" for kind in BACKGROUNDS[1:]))
    for rendering in RENDERING:
        speeds = [best[(rendering, kind)] for kind in BACKGROUNDS]
        print(f"{rendering:<26}" + "".join(f"{speed:>10.1f}" for speed in speeds)
              + "".join(f"{speed / speeds[0]:>13.2f}" for speed in speeds[1:]))


if __name__ == "__main__":
    main()
