"""Benchmark one DrQ-v2 update on the CPU against a same-run fp32 2048x2048 matmul.

    python benchmarks/bench_update.py [--batch-size 256] [--repeats 5]

Everything goes through the package: ``srl.config.load_config``, ``srl.agents.make_agent`` and a
``srl.data.replay.Batch`` of random uint8 9x84x84 frames. FLOPs are counted once, over one real update,
with ``torch.utils.flop_counter.FlopCounterMode``. Update and matmul timings are interleaved (matmul, fp32
update, bf16 update, per round) and the best of ``--repeats`` rounds is kept, so a noisy neighbour moves
all of them alike.
"""

import argparse
import time

import torch
from torch.utils.flop_counter import FlopCounterMode

from srl.agents import make_agent
from srl.config import load_config
from srl.data.replay import Batch

OBS_SHAPE = (9, 84, 84)
ACTION_DIM = 6
STEP = 10_000_000  # past the stddev schedule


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


def time_update(agent, batch, calls=1):
    start = time.perf_counter()
    for _ in range(calls):
        agent.update(batch, STEP)
    return (time.perf_counter() - start) / calls


def time_matmul(a, b, out, calls):
    start = time.perf_counter()
    for _ in range(calls):
        torch.mm(a, b, out=out)
    return (time.perf_counter() - start) / calls


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=5, help="timed rounds; the best is kept")
    parser.add_argument("--warmup", type=int, default=2, help="untimed updates per agent first")
    parser.add_argument("--matmul-calls", type=int, default=10, help="matmuls per timed matmul round")
    parser.add_argument("--no-bf16", action="store_true")
    args = parser.parse_args()

    generator = torch.Generator().manual_seed(0)
    batch = make_batch(args.batch_size, generator)
    precisions = ["fp32"] + ([] if args.no_bf16 else ["bf16"])
    agents = {p: make(p) for p in precisions}
    n = 2048
    a, b = torch.randn(n, n, generator=generator), torch.randn(n, n, generator=generator)
    out = torch.empty(n, n)
    matmul_flops = 2 * n ** 3

    flops = {}
    for p, agent in agents.items():
        for _ in range(args.warmup):
            agent.update(batch, STEP)
        flops[p] = count_flops(agent, batch)
    time_matmul(a, b, out, 3)

    best = {"matmul": float("inf"), **{p: float("inf") for p in precisions}}
    for _ in range(args.repeats):
        best["matmul"] = min(best["matmul"], time_matmul(a, b, out, args.matmul_calls))
        for p, agent in agents.items():
            best[p] = min(best[p], time_update(agent, batch))
    best["matmul"] = min(best["matmul"], time_matmul(a, b, out, args.matmul_calls))

    matmul_gflops = matmul_flops / best["matmul"] / 1e9
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, batch {args.batch_size}, "
          f"obs {'x'.join(map(str, OBS_SHAPE))}, best of {args.repeats}")
    print(f"{'what':<26}{'ms':>10}{'GFLOP':>10}{'GFLOP/s':>10}{'/ matmul':>10}")
    print(f"{'fp32 matmul 2048^3':<26}{best['matmul'] * 1e3:>10.2f}{matmul_flops / 1e9:>10.2f}"
          f"{matmul_gflops:>10.1f}{1.0:>10.3f}")
    for p in precisions:
        gflops = flops[p] / best[p] / 1e9
        print(f"{p + ' update':<26}{best[p] * 1e3:>10.1f}{flops[p] / 1e9:>10.2f}{gflops:>10.1f}"
              f"{gflops / matmul_gflops:>10.3f}")
    if "bf16" in best:
        print(f"speedup fp32 -> bf16: {best['fp32'] / best['bf16']:.2f}x")


if __name__ == "__main__":
    main()
