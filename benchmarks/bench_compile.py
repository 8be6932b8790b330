"""Eager vs compiled (``compile=true``) DrQ-v2 update, side by side in one process, on this machine's device.

    python benchmarks/bench_compile.py [--agents drqv2 srl] [--batch-size 256] [--repeats 10] [--device cpu]

Per agent: two agents from the same seed and config (default sizes: hidden 1024, feature 50), one with
``compile=true``; the same batch of random uint8 9x84x84 frames and 6-d actions (with SRL's window) for both.
The first compiled update (the compilation) is timed on its own, then both run ``--warmup`` updates, then
``--repeats`` rounds each time one eager and one compiled update back to back (interleaved, so both see the
same load from anything else on the machine); best and median per mode, and eager / compiled of the bests.
The step advances every update, so the exploration std changes as in training.
"""

import argparse
import statistics
import time

import torch

from srl.agents import make_agent
from bench_objectives import make_batch  # beside this file
from srl.config import load_config

OBS_SHAPE = (9, 84, 84)
ACTION_DIM = 6
STEP = 10_000  # inside the default stddev schedule: the std differs at every update


def make(name, compile, batch_size, device, extra):
    torch.manual_seed(0)
    cfg = load_config([f"agent={name}", f"batch_size={batch_size}", f"compile={str(compile).lower()}", *extra])
    return make_agent(cfg, OBS_SHAPE, torch.uint8, ACTION_DIM, device)


def timed(agent, batch, step, device):
    if device.type == "cuda":
        torch.cuda.synchronize(device)
    start = time.perf_counter()
    metrics = agent.update(batch, step)
    if device.type == "cuda":
        torch.cuda.synchronize(device)
    else:
        metrics["critic_loss"].item()
    return time.perf_counter() - start


def bench(name, args, device):
    eager = make(name, False, args.batch_size, device, args.override)
    compiled = make(name, True, args.batch_size, device, args.override)
    batch = make_batch(args.batch_size, max(eager.window, 1), torch.Generator().manual_seed(1)).to(device)
    step = STEP
    compile_time = timed(compiled, batch, step, device)
    for _ in range(args.warmup):
        step += 1
        timed(eager, batch, step, device)
        timed(compiled, batch, step, device)
    times = {"eager": [], "compiled": []}
    for _ in range(args.repeats):
        step += 1
        times["eager"].append(timed(eager, batch, step, device))
        times["compiled"].append(timed(compiled, batch, step, device))
    best = {mode: min(values) for mode, values in times.items()}
    median = {mode: statistics.median(values) for mode, values in times.items()}
    print(f"{name:6s} batch {args.batch_size}: eager best {best['eager'] * 1e3:7.1f} ms (median "
          f"{median['eager'] * 1e3:7.1f}) | compiled best {best['compiled'] * 1e3:7.1f} ms (median "
          f"{median['compiled'] * 1e3:7.1f}) | eager/compiled {best['eager'] / best['compiled']:.2f}x best, "
          f"{median['eager'] / median['compiled']:.2f}x median | first compiled update {compile_time:.0f} s",
          flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--agents", nargs="+", default=["drqv2", "srl"])
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--override", nargs="*", default=[], help="extra config overrides, e.g. precision=bf16")
    args = parser.parse_args()
    device = torch.device(args.device)
    print(f"torch {torch.__version__}, device {device}, {torch.get_num_threads()} threads", flush=True)
    for name in args.agents:
        bench(name, args, device)


if __name__ == "__main__":
    main()
