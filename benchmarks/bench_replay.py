"""Benchmark the replay buffer at the paper's size: memory per transition and the cost of a batch.

    python benchmarks/bench_replay.py [--batch-size 256] [--repeats 20]

Two ``srl.data.replay.ReplayBuffer`` of capacity 200000 (3x84x84 uint8 frames, frame stack 3, 3-step
returns, 6-d actions), filled through the public ``add_first`` / ``add`` API with 500-step episodes of
random frames: one holds 1e4 transitions, the other is full (~2e5). Batches are drawn from both in
alternation and the best of ``--repeats`` is kept, so the ratio compares like with like.
Targets: <= 1.05 frames per transition, <= 8 ms per batch of 256, t(2e5) / t(1e4) <= 1.3.
"""

import argparse
import time

import torch

from srl.data.replay import ReplayBuffer

CAPACITY = 200_000
FRAME = (3, 84, 84)
FRAME_BYTES = 3 * 84 * 84  # 21168
ACTION_DIM = 6
EPISODE = 500


def fill(buffer, transitions, generator):
    """Append 500-step episodes (truncated at the end, as DMC's time limit does) until `transitions`.

    Returns the seconds spent inside add_first/add (drawing the random frames is not counted).
    """
    stored, seconds = 0, 0.0
    while stored < transitions:
        frames = torch.randint(0, 256, (EPISODE + 1, *FRAME), dtype=torch.uint8, generator=generator)
        actions = torch.rand(EPISODE, ACTION_DIM, generator=generator) * 2 - 1
        rewards = torch.rand(EPISODE, generator=generator).tolist()
        start = time.perf_counter()
        buffer.add_first(frames[0])
        for t in range(EPISODE):
            buffer.add(actions[t], rewards[t], frames[t + 1], terminated=False, truncated=t == EPISODE - 1)
        seconds += time.perf_counter() - start
        stored += EPISODE
    return seconds


def time_sample(buffer, batch_size, window):
    start = time.perf_counter()
    buffer.sample(batch_size, window=window)
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=20, help="timed batches per buffer and window; best kept")
    parser.add_argument("--full", type=int, default=CAPACITY, help="transitions written to the large buffer")
    args = parser.parse_args()

    generator = torch.Generator().manual_seed(0)
    small = ReplayBuffer(CAPACITY, FRAME, torch.uint8, ACTION_DIM, frame_stack=3, nstep=3, seed=1)
    large = ReplayBuffer(CAPACITY, FRAME, torch.uint8, ACTION_DIM, frame_stack=3, nstep=3, seed=2)
    start = time.perf_counter()
    add_s = fill(small, 10_000, generator) + fill(large, args.full, generator)
    fill_s = time.perf_counter() - start
    written = small.num_written + large.num_written

    frames_per_transition = small.bytes_per_transition(episode_length=EPISODE) / FRAME_BYTES
    best = {}
    for window in (0, 2):
        for buffer in (small, large):
            for _ in range(3):  # warm-up
                buffer.sample(args.batch_size, window=window)
    for _ in range(args.repeats):
        for window in (0, 2):
            for name, buffer in (("1e4", small), ("2e5", large)):
                key = (name, window)
                best[key] = min(best.get(key, float("inf")), time_sample(buffer, args.batch_size, window))

    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; filled {written} entries of random frames "
          f"in {fill_s:.1f} s, {add_s:.1f} s of it in add_first/add ({add_s / written * 1e6:.1f} us per entry)")
    print(f"stored transitions: small {len(small)}, large {len(large)} (capacity {CAPACITY})")
    print(f"{'what':<44}{'value':>10}{'target':>10}")
    print(f"{'bytes per transition / 21168 (one frame)':<44}{frames_per_transition:>10.4f}{'<= 1.05':>10}")
    for window in (0, 2):
        suffix = "" if window == 0 else f", window={window}"
        for name in ("1e4", "2e5"):
            target = "<= 8" if (window == 0 and name == "2e5") else ""
            print(f"{'ms per batch of ' + str(args.batch_size) + ', ' + name + ' stored' + suffix:<44}"
                  f"{best[(name, window)] * 1e3:>10.2f}{target:>10}")
        ratio = best[("2e5", window)] / best[("1e4", window)]
        print(f"{'ratio t(2e5) / t(1e4)' + suffix:<44}{ratio:>10.3f}{'<= 1.3' if window == 0 else '':>10}")


if __name__ == "__main__":
    main()
