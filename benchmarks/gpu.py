"""The prepared GPU benchmark: update times eager and compiled, and SRL's frames per hour with 1 and 8 envs.

    bash benchmarks/gpu.sh                # on a machine with a CUDA GPU, as is (about 10 minutes on one H100)
    bash benchmarks/gpu.sh --small        # the same code on a CPU with a tiny budget (CI runs it this way)

0. On CUDA: whether sampling and an update (eager, compiled) run without a host sync.
1. The update of DrQ-v2 and of SRL at batch 256 on 9x84x84 frames (6-d actions, every stacked frame and the
   window on the device), eager and with ``compile=true`` (on CUDA: CUDA graphs, capturable fused Adam): the
   median ms over ``--repeats`` updates after ``--warmup``, and compiled / eager.
2. SRL on dmc/walker_walk from pixels with the GPU data path (``replay_device=same``, compiled update): the
   frames per hour of the learning phase (the seed phase excluded), with ``num_envs`` = each of ``--envs``, and
   where the time went (env steps and their rendering, acting, updating), read from the runs' train.csv.

Everything is printed as one table and written as JSON to ``--out`` (default ``gpu_benchmark.json``). Targets
on one H100: the compiled SRL update under 3 ms, and 1 million frames per hour or more.
"""

import argparse
import json
import os
import platform
import sys
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from srl.agents import make_agent  # noqa: E402
from srl.analysis.speed import speed  # noqa: E402
from srl.config import load_config  # noqa: E402
from srl.data.replay import Batch  # noqa: E402
from srl.train.trainer import Trainer  # noqa: E402

STEP = 10**6 + 2  # past every schedule, and not one of DrM's perturbation steps


def random_batch(batch_size, device, window, obs_shape=(9, 84, 84), action_dim=6):
    frames = lambda *lead: torch.randint(0, 256, (*lead, *obs_shape), dtype=torch.uint8, device=device)  # noqa: E731
    return Batch(obs=frames(batch_size), action=torch.rand(batch_size, action_dim, device=device) * 2 - 1,
                 reward=torch.rand(batch_size, 1, device=device),
                 discount=torch.full((batch_size, 1), 0.97, device=device), next_obs=frames(batch_size),
                 window_obs=frames(batch_size, window),
                 window_action=torch.rand(batch_size, window, action_dim, device=device) * 2 - 1,
                 window_reward=torch.rand(batch_size, window, device=device),
                 window_mask=torch.ones(batch_size, window, device=device))


def fresh_compiler():
    """Forget earlier agents' compiled code: Dynamo keeps 8 entries per function, and every agent's optimisers
    share ``Optimizer.step``'s, so a third compiled agent in one process would step its Adams eagerly."""
    torch._dynamo.reset()


def time_update(device, agent_name="drqv2", overrides=(), batch_size=256, repeats=20, warmup=5):
    """Median ms of one update (``overrides`` such as compile=true), the batch already on ``device``."""
    fresh_compiler()
    torch.manual_seed(0)
    cfg = load_config([f"agent={agent_name}", f"device={device.type}", *overrides])
    agent = make_agent(cfg, (9, 84, 84), torch.uint8, 6, device)
    batch = random_batch(batch_size, device, max(agent.window, 1))
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    for _ in range(warmup):  # the first calls compile (and record the CUDA graphs)
        agent.update(batch, STEP)
    times = []
    for _ in range(repeats):
        sync()
        started = time.perf_counter()
        agent.update(batch, STEP)
        sync()
        times.append(time.perf_counter() - started)
    return sorted(times)[len(times) // 2] * 1e3


def host_syncs(device, agent_name, overrides=(), batch_size=256):
    """None if sampling from a device-resident buffer and one update run without a host sync (CUDA's sync debug
    mode raises at the first one), else where the first sync happened."""
    import traceback

    from srl.data.replay import ReplayBuffer

    fresh_compiler()
    torch.manual_seed(0)
    cfg = load_config([f"agent={agent_name}", f"device={device.type}", *overrides])
    agent = make_agent(cfg, (9, 84, 84), torch.uint8, 6, device)
    lanes = 8  # as with num_envs=8: the multi-lane draw
    buffer = ReplayBuffer(8000, (3, 84, 84), torch.uint8, 6, device=device, sync_free=True, num_lanes=lanes)
    frame = lambda: torch.randint(0, 256, (3, 84, 84), dtype=torch.uint8).numpy()  # noqa: E731
    action = lambda: (torch.rand(6) * 2 - 1).numpy()  # noqa: E731
    for lane in range(lanes):
        for _ in range(2):
            buffer.add_first(frame(), lane=lane)
            for t in range(1, 200):
                buffer.add(action(), 0.0, frame(), False, t == 199, lane=lane)
        buffer.add_first(frame(), lane=lane)  # an open episode, written to below
    for _ in range(10):  # warm up: the compile, the graphs' recording, the buffer's one check
        agent.update(buffer.sample(batch_size, window=agent.window, window_obs=agent.window_obs), STEP)
    torch.cuda.synchronize()
    torch.cuda.set_sync_debug_mode("error")
    try:
        for _ in range(3):
            for lane in range(lanes):
                buffer.add(action(), 0.0, frame(), False, False, lane=lane)
            agent.update(buffer.sample(batch_size, window=agent.window, window_obs=agent.window_obs), STEP)
        return None
    except RuntimeError:
        frames = [f for f in traceback.extract_tb(sys.exc_info()[2]) if "/srl/" in f.filename]
        return f"{frames[-1].filename.split('/srl/')[-1]}:{frames[-1].lineno}" if frames else "inside torch"
    finally:
        torch.cuda.set_sync_debug_mode("default")


def frames_per_hour(device, num_envs, frames, seed_frames, extra=()):
    fresh_compiler()
    with tempfile.TemporaryDirectory() as runs_dir:
        cfg = load_config(["agent=srl", "task=dmc/walker_walk", f"device={device.type}", "replay_device=same",
                           f"num_envs={num_envs}", f"num_train_frames={frames}", f"num_seed_frames={seed_frames}",
                           "num_eval_episodes=0", "save_checkpoint=false", "use_tb=false",
                           f"runs_dir={runs_dir}", *extra])
        started = time.perf_counter()
        run_dir = Trainer(cfg, quiet=True).run()
        wall = time.perf_counter() - started
        # The first learning round holds the first update, and so the compilation: left out for every N.
        measured = speed(run_dir / "train.csv", after_frame=seed_frames, skip=1)
    return {"num_envs": num_envs, "wall_s": wall, **measured}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", action="store_true", help="a tiny budget that runs on a CPU in minutes")
    parser.add_argument("--batch-size", type=int)
    parser.add_argument("--repeats", type=int)
    parser.add_argument("--warmup", type=int)
    parser.add_argument("--frames", type=int, help="training frames per walker_walk run, the seed phase included")
    parser.add_argument("--seed-frames", type=int)
    parser.add_argument("--envs", type=int, nargs="+")
    parser.add_argument("--out", default="gpu_benchmark.json")
    parser.add_argument("--only", nargs="+", default=["updates", "syncs", "runs"], choices=["updates", "syncs", "runs"],
                        help="the stages to run (each can be run alone, within a time limit)")
    args = parser.parse_args(argv)
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    small = dict(batch_size=16, repeats=3, warmup=2, frames=2400, seed_frames=400, envs=[1, 2])
    full = dict(batch_size=256, repeats=50, warmup=10, frames=44_000, seed_frames=4000, envs=[1, 8])
    for key, value in (small if args.small else full).items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    # The small run keeps the code paths and shrinks what costs: episodes, networks, frames.
    run_extra = ["max_episode_frames=400", "hidden_dim=64", "batch_size=16"] if args.small else []
    run_extra.append("device_pipeline=true")  # the GPU data path, on a CPU too (replay_device=same below)
    name = torch.cuda.get_device_name(0) if device.type == "cuda" else platform.processor() or "cpu"
    print(f"device: {name}; torch {torch.__version__}; {os.cpu_count()} CPU cores", flush=True)
    result = {"device": name, "torch": torch.__version__, "cpu_cores": os.cpu_count(), "updates": {},
              "host_syncs": {}, "runs": [], "failures": []}

    def save():  # after every figure: a stage that fails or a time limit loses nothing measured before
        with open(args.out, "w") as f:
            json.dump(result, f, indent=2)

    def stage(what, measure):
        try:
            measure()
        except Exception as error:  # noqa: BLE001 - reported, and the next figure is still measured
            result["failures"].append(f"{what}: {type(error).__name__}: {error}")
            print(f"{what}: FAILED ({type(error).__name__}: {error})", flush=True)
        save()

    def updates(agent_name):
        eager = time_update(device, agent_name, ["compile=false"], args.batch_size, args.repeats, args.warmup)
        result["updates"][agent_name] = {"eager_ms": eager}
        compiled = time_update(device, agent_name, ["compile=true"], args.batch_size, args.repeats, args.warmup)
        result["updates"][agent_name]["compiled_ms"] = compiled
        print(f"update {agent_name:5s} batch {args.batch_size}: eager {eager:8.2f} ms  compiled {compiled:8.2f} ms  "
              f"compiled/eager {compiled / eager:.2f}", flush=True)

    def syncs(agent_name, mode):
        where = host_syncs(device, agent_name, [mode], args.batch_size)
        result["host_syncs"][f"{agent_name} {mode}"] = where
        print(f"sample + update {agent_name} {mode}: " + ("no host sync" if where is None
                                                          else f"a host sync at {where}"), flush=True)

    def run(num_envs):
        measured = frames_per_hour(device, num_envs, args.frames, args.seed_frames, ["compile=true", *run_extra])
        result["runs"].append(measured)
        print(f"srl walker_walk num_envs={num_envs}: {measured['frames_per_hour']:,.0f} frames/hour over "
              f"{measured['frames']} learning frames (env {measured['env_s']:.1f} s, of which render "
              f"{measured['render_s']:.1f} s; act {measured['act_s']:.1f} s; update {measured['update_s']:.1f} s)",
              flush=True)

    if "updates" in args.only:
        for agent_name in ("drqv2", "srl"):
            stage(f"update {agent_name}", lambda: updates(agent_name))
    if "syncs" in args.only and device.type == "cuda":
        for agent_name in ("drqv2", "srl"):
            for mode in ("compile=false", "compile=true"):
                stage(f"host syncs {agent_name} {mode}", lambda: syncs(agent_name, mode))
    if "runs" in args.only:
        for num_envs in args.envs:
            stage(f"run num_envs={num_envs}", lambda: run(num_envs))
    if device.type == "cuda" and result["runs"] and "srl" in result["updates"]:
        srl_ms = result["updates"]["srl"].get("compiled_ms", float("nan"))
        best = max(measured["frames_per_hour"] for measured in result["runs"])
        print(f"targets: compiled SRL update {srl_ms:.2f} ms (< 3), best {best:,.0f} frames/hour (>= 1,000,000)")
    print(f"wrote {args.out}" + (f"; {len(result['failures'])} stage(s) failed" if result["failures"] else ""))
    return 1 if result["failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
