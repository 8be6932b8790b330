"""Benchmark one DrQ-v2 update on the CPU against a same-run fp32 2048x2048 matmul.

    python benchmarks/bench_update.py [--batch-size 256] [--repeats 20]

Everything goes through the package: ``srl.config.load_config``, ``srl.agents.make_agent`` and a
``srl.data.replay.Batch`` of random uint8 9x84x84 frames, 6-d actions, at a step past the stddev schedule.
FLOPs are counted once per precision, over one real update, with ``torch.utils.flop_counter.FlopCounterMode``
(the same count for fp32 and bf16: autocast changes dtypes, not the arithmetic). Timing is interleaved:
each round times a block of back-to-back matmuls (as long as about one fp32 update, so both see the same
exposure to a busy neighbour), one fp32 update and one bf16 update; the best of ``--repeats`` rounds is
kept for each (the median is printed too). A dispatch-mode pass over one bf16
update reports which dtypes the convs and matmuls actually ran in and the dtype of the losses.

Targets (2 threads): fp32 update >= 0.55x the matmul's GFLOP/s; bf16 update >= 1.3x.
"""

import argparse
import time
from collections import Counter

import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils.flop_counter import FlopCounterMode

from srl.agents import make_agent
from srl.config import load_config
from srl.data.replay import Batch

OBS_SHAPE = (9, 84, 84)
ACTION_DIM = 6
STEP = 10_000_000  # past the stddev schedule
MATMUL_N = 2048


def make_batch(batch_size, generator):
    def frames():
        return torch.randint(0, 256, (batch_size, *OBS_SHAPE), dtype=torch.uint8, generator=generator)

    return Batch(obs=frames(), action=torch.rand(batch_size, ACTION_DIM, generator=generator) * 2 - 1,
                 reward=torch.rand(batch_size, 1, generator=generator),
                 discount=torch.full((batch_size, 1), 0.99 ** 3), next_obs=frames())


def make(precision):
    torch.manual_seed(0)
    cfg = load_config([f"precision={precision}"])
    return make_agent(cfg, OBS_SHAPE, torch.uint8, ACTION_DIM, "cpu")


def count_flops(agent, batch):
    with FlopCounterMode(display=False) as counter:
        agent.update(batch, STEP)
    return counter.get_total_flops()


class DtypeCensus(TorchDispatchMode):
    """Counts (kind, dtype of the first tensor argument) for convolutions and matmuls."""

    KINDS = {"convolution": "conv", "convolution_pointwise": "conv", "convolution_backward": "conv backward",
             "mm": "matmul", "addmm": "matmul", "bmm": "matmul"}

    def __init__(self):
        super().__init__()
        self.census = Counter()

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        name = func._overloadpacket.__name__.lstrip("_")
        kind = self.KINDS.get(name)
        if kind is not None:
            first = next(a for a in args if isinstance(a, torch.Tensor))
            self.census[(kind, str(first.dtype).replace("torch.", ""))] += 1
        return func(*args, **(kwargs or {}))


def dtype_report(agent, batch):
    with DtypeCensus() as mode:
        metrics = agent.update(batch, STEP)
    ops = ", ".join(f"{kind} {dtype} x{n}" for (kind, dtype), n in sorted(mode.census.items()))
    losses = ", ".join(f"{k} {str(metrics[k].dtype).replace('torch.', '')}" for k in ("critic_loss", "actor_loss"))
    return ops, losses


def time_update(agent, batch):
    start = time.perf_counter()
    agent.update(batch, STEP)
    return time.perf_counter() - start


def time_matmul(a, b, out, calls):
    """Seconds per matmul over a block of `calls` back-to-back ones (a block lasts about one update)."""
    start = time.perf_counter()
    for _ in range(calls):
        torch.mm(a, b, out=out)
    return (time.perf_counter() - start) / calls


def cpu_flags():
    try:
        with open("/proc/cpuinfo") as f:
            flags = next(line for line in f if line.startswith("flags")).split()
    except (OSError, StopIteration):
        return "unknown"
    wanted = ("avx512f", "avx512_bf16", "amx_bf16", "amx_tile")
    return " ".join(flag for flag in wanted if flag in flags) or "none of avx512f/avx512_bf16/amx"


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=20, help="timed rounds; the best is kept")
    parser.add_argument("--warmup", type=int, default=2, help="untimed updates per agent first")
    parser.add_argument("--matmul-calls", type=int, default=10,
                        help="matmuls per timed block, one block per round (~ the fp32 update's duration)")
    parser.add_argument("--no-bf16", action="store_true")
    args = parser.parse_args()

    generator = torch.Generator().manual_seed(0)
    batch = make_batch(args.batch_size, generator)
    precisions = ["fp32"] + ([] if args.no_bf16 else ["bf16"])
    agents = {p: make(p) for p in precisions}
    a = torch.randn(MATMUL_N, MATMUL_N, generator=generator)
    b = torch.randn(MATMUL_N, MATMUL_N, generator=generator)
    out = torch.empty(MATMUL_N, MATMUL_N)
    matmul_flops = 2 * MATMUL_N ** 3

    flops = {}
    for p, agent in agents.items():
        for _ in range(args.warmup):
            agent.update(batch, STEP)
        flops[p] = count_flops(agent, batch)
    census = dtype_report(agents["bf16"], batch) if "bf16" in agents else None
    time_matmul(a, b, out, 3)  # warm-up

    times = {"matmul": [], **{p: [] for p in precisions}}
    for _ in range(args.repeats):
        times["matmul"].append(time_matmul(a, b, out, args.matmul_calls))
        for p, agent in agents.items():
            times[p].append(time_update(agent, batch))
    times["matmul"].append(time_matmul(a, b, out, args.matmul_calls))
    best = {k: min(v) for k, v in times.items()}
    median = {k: sorted(v)[len(v) // 2] for k, v in times.items()}

    matmul_gflops = matmul_flops / best["matmul"] / 1e9
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, CPU capability "
          f"{torch.backends.cpu.get_cpu_capability()}, flags: {cpu_flags()}")
    print(f"batch {args.batch_size}, obs {'x'.join(map(str, OBS_SHAPE))} uint8, action_dim {ACTION_DIM}, "
          f"best of {args.repeats} interleaved rounds")
    print(f"{'what':<22}{'best ms':>9}{'median':>9}{'GFLOP':>9}{'GFLOP/s':>10}{'/ matmul':>10}{'target':>9}")
    print(f"{'fp32 matmul 2048^3':<22}{best['matmul'] * 1e3:>9.2f}{median['matmul'] * 1e3:>9.2f}"
          f"{matmul_flops / 1e9:>9.2f}{matmul_gflops:>10.1f}{1.0:>10.3f}{'':>9}")
    targets = {"fp32": ">= 0.55", "bf16": ">= 1.3"}
    for p in precisions:
        gflops = flops[p] / best[p] / 1e9
        print(f"{p + ' update':<22}{best[p] * 1e3:>9.1f}{median[p] * 1e3:>9.1f}{flops[p] / 1e9:>9.2f}"
              f"{gflops:>10.1f}{gflops / matmul_gflops:>10.3f}{targets[p]:>9}")
    if "bf16" in best:
        print(f"speedup fp32 -> bf16: {best['fp32'] / best['bf16']:.2f}x")
        ops, losses = census
        print(f"bf16 update ran: {ops}; losses: {losses}")


if __name__ == "__main__":
    main()
