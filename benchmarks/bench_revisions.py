"""Update time of every method under two revisions of srl, side by side: did a refactor slow anything down?

    git worktree add /tmp/old <revision>
    python benchmarks/bench_revisions.py /tmp/old/src src [--rounds 3] [--repeats 5]

Each round times, for each revision in turn (a child process with ``PYTHONPATH=<src>``), ``--repeats`` eager
updates of each method on a pixel batch of 256 after two warm-up updates; the best over all rounds is kept per
revision and method, and the ratio new / old printed. Alternating the revisions round by round gives both the
same exposure to whatever else the machine runs.
"""

import argparse
import json
import os
import subprocess
import sys

METHODS = ("drqv2", "srl", "dbc", "kemertas", "drm")
CHILD = r"""
import json, sys, time
import torch
from srl.agents import make_agent
from srl.config import load_config
from srl.data.replay import Batch

torch.set_num_threads(int(sys.argv[3]))
g = torch.Generator().manual_seed(0)
B, A = 256, 6
def frames(*lead):
    return torch.randint(0, 256, (B, *lead, 9, 84, 84), dtype=torch.uint8, generator=g)
out = {}
for name in sys.argv[1].split(","):
    torch.manual_seed(0)
    agent = make_agent(load_config([f"agent={name}", f"batch_size={B}"]), (9, 84, 84), torch.uint8, A, "cpu")
    w = agent.window
    batch = Batch(obs=frames(), action=torch.rand(B, A, generator=g) * 2 - 1, reward=torch.rand(B, 1, generator=g),
                  discount=torch.full((B, 1), 0.97), next_obs=frames(),
                  window_obs=frames(agent.window_obs) if agent.window_obs else None,
                  window_action=torch.rand(B, w, A, generator=g) * 2 - 1 if w else None,
                  window_reward=torch.rand(B, w, generator=g) if w else None,
                  window_mask=torch.ones(B, w) if w else None)
    times = []
    for i in range(2 + int(sys.argv[2])):
        start = time.perf_counter()
        agent.update(batch, 10_000_000)
        times.append(time.perf_counter() - start)
    out[name] = min(times[2:])
print(json.dumps(out))
"""


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("old", help="the old revision's src directory")
    parser.add_argument("new", help="the new revision's src directory")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--methods", default=",".join(METHODS))
    args = parser.parse_args()
    best = {"old": {}, "new": {}}
    for _ in range(args.rounds):
        for label, src in (("old", args.old), ("new", args.new)):
            env = dict(os.environ, PYTHONPATH=os.path.abspath(src))
            done = subprocess.run([sys.executable, "-c", CHILD, args.methods, str(args.repeats), str(args.threads)],
                                  env=env, capture_output=True, text=True, check=True)
            for name, seconds in json.loads(done.stdout.strip().splitlines()[-1]).items():
                best[label][name] = min(best[label].get(name, seconds), seconds)
    print("| method | old ms | new ms | new / old |")
    print("|---|---|---|---|")
    for name in args.methods.split(","):
        old, new = best["old"][name] * 1e3, best["new"][name] * 1e3
        print(f"| {name} | {old:.1f} | {new:.1f} | {new / old:.3f} |")


if __name__ == "__main__":
    main()
