"""Benchmark a pixel suite: agent steps per second with the three rendering settings.

    python benchmarks/bench_env.py [--task dmc/walker_walk] [--steps 200] [--repeats 5]
    python benchmarks/bench_env.py --task metaworld/pick-place --steps 60 --repeats 3
    python benchmarks/bench_env.py --task adroit/pen --steps 60 --repeats 3

The env is built as training builds it, ``srl.envs.make_env`` (action repeat 2, 84x84 pixels; MetaWorld
and Adroit in a process of their own), with default rendering, ``fast_render=true``, and
``fast_render=true msaa=false``, random actions. The three envs run in alternation, ``--steps`` agent steps
per round; the best round of each is kept, so a busy neighbour moves all three alike. Resets happen
outside the timed rounds.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco (srl.envs.gl does the same)

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from srl.config import load_config  # noqa: E402
from srl.envs import make_env  # noqa: E402

SETTINGS = {
    "default": [],
    "fast_render": ["fast_render=true"],
    "fast_render, msaa=False": ["fast_render=true", "msaa=false"],
}


def run(env, rng, steps):
    """Time `steps` agent steps with random actions (resetting untimed whenever an episode ends)."""
    elapsed = 0.0
    for _ in range(steps):
        action = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        elapsed += time.perf_counter() - start
        if terminated or truncated:
            env.reset()
    return steps / elapsed


def race(envs, steps, repeats):
    """Warm each env up, then time them in alternation, ``repeats`` rounds of ``steps`` agent steps; returns the
    best round's steps/s of each and closes them."""
    rngs = {name: np.random.default_rng(0) for name in envs}
    for name, env in envs.items():
        obs, _ = env.reset()
        assert obs.shape == (3, 84, 84) and obs.dtype == np.uint8, obs.shape
        run(env, rngs[name], 10)  # warm-up: GL context, shaders, first renders
    best = dict.fromkeys(envs, 0.0)
    for _ in range(repeats):
        for name, env in envs.items():
            best[name] = max(best[name], run(env, rngs[name], steps))
    for env in envs.values():
        env.close()
    return best


def arguments(doc, task_help="suite/name; a bare name is a dmc task"):
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=200, help="agent steps per timed round")
    parser.add_argument("--repeats", type=int, default=5, help="timed rounds per env; the best is kept")
    parser.add_argument("--task", default="dmc/walker_walk", help=task_help)
    return parser.parse_args()


def main():
    args = arguments(__doc__)
    task = args.task if "/" in args.task else f"dmc/{args.task}"

    envs = {name: make_env(load_config([f"task={task}", "action_repeat=2", "image_size=84", *overrides]), seed=0)
            for name, overrides in SETTINGS.items()}
    best = race(envs, args.steps, args.repeats)

    import mujoco

    print(f"{task}, action repeat 2, 84x84, MUJOCO_GL={os.environ.get('MUJOCO_GL')}, mujoco "
          f"{mujoco.__version__}, best of {args.repeats} rounds of {args.steps} steps")
    print(f"{'rendering':<28}{'steps/s':>10}{'frames/s':>10}{'/ default':>11}")
    for name in envs:
        print(f"{name:<28}{best[name]:>10.1f}{2 * best[name]:>10.1f}{best[name] / best['default']:>11.2f}")


if __name__ == "__main__":
    main()
