"""Benchmark the SRL, DBC, DrM, Kemertas et al., MICo, SimSR, RAP and DeepMDP updates against DrQ-v2's, measured side by side in one run.

    python benchmarks/bench_objectives.py [--batch-size 256] [--repeats 10] [--precision fp32]

Each agent is built by ``srl.agents.make_agent`` from its ``agent=`` config (Table 3 defaults) and updated
on the same random batch of uint8 9x84x84 frames with a T-step window (actions, rewards, the stacked next
observation), as the trainer samples it. Rounds interleave the agents; the best of ``--repeats``
rounds is kept (the median is printed too) and each objective is reported as a ratio to DrQ-v2.
Extra options are passed on as overrides, e.g. ``srl.model_batch_size=0`` or ``srl.latent=head``. Each
objective is also timed with its other encoder steps (``encoder_step``): a step of its own after or before the
critic's costs a second encoder forward and backward.

Targets: SRL <= 1.15x DrQ-v2 (the pairs reuse the batch's latents; the latent model and f_theta are small MLPs;
the only extra encoder work is the no-grad pass over the latent model's srl.model_batch_size next frames);
DrM <= 1.1x (the dormant ratio reuses the actor's forward; the value net's trunk is the extra work); MICo,
SimSR, RAP and DeepMDP <= 1.25x. The
timed step is not a multiple of DrM's perturbation interval, whose rare resets are not part of the cost.
"""

import argparse
import time

import torch

from srl.agents import make_agent
from srl.config import load_config
from srl.data.replay import Batch

OBS_SHAPE = (9, 84, 84)
ACTION_DIM = 6
STEP = 10_000_002  # past the stddev schedule, and not a perturbation step of DrM
# Each method at its defaults, and the objectives with their other encoder steps (srl/agents/objectives/base.py):
# summed with the critic's (one backward), or a second step with an Adam of its own, after or before it.
VARIANTS = {"drqv2": [], "srl": [], "srl after": ["srl.encoder_step=after"],
            "srl before": ["srl.encoder_step=before"], "dbc": [], "dbc summed": ["dbc.encoder_step=summed"],
            "drm": [], "kemertas": [], "kemertas summed": ["kemertas.encoder_step=summed"],
            "mico": [], "mico perm": ["mico.pairs=permutation"],
            "mico online": ["mico.target_current=false"], "simsr online": ["simsr.target_model_input=false"],
            "simsr summed online": ["simsr.encoder_step=summed", "simsr.target_model_input=false"], "simsr": [], "simsr summed": ["simsr.encoder_step=summed"],
            "rap": [], "rap summed": ["rap.encoder_step=summed"], "deepmdp": [],
            "deepmdp summed": ["deepmdp.encoder_step=summed"]}


def make_batch(batch_size, window, generator):
    def frames(*lead):
        return torch.randint(0, 256, (*lead, *OBS_SHAPE), dtype=torch.uint8, generator=generator)

    return Batch(obs=frames(batch_size), action=torch.rand(batch_size, ACTION_DIM, generator=generator) * 2 - 1,
                 reward=torch.rand(batch_size, 1, generator=generator),
                 discount=torch.full((batch_size, 1), 0.99 ** 3), next_obs=frames(batch_size),
                 window_obs=frames(batch_size, 1),
                 window_action=torch.rand(batch_size, window, ACTION_DIM, generator=generator) * 2 - 1,
                 window_reward=torch.rand(batch_size, window, generator=generator),
                 window_mask=torch.ones(batch_size, window))


def timed_update(agent, batch):
    start = time.perf_counter()
    agent.update(batch.to("cpu"), STEP)
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=10, help="timed rounds; the best is kept")
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--precision", default="fp32", choices=("fp32", "bf16"))
    parser.add_argument("--only", nargs="*", help="time these variants (and drqv2) alone, e.g. --only mico simsr")
    parser.add_argument("overrides", nargs="*", help="config overrides for every agent, key=value")
    args = parser.parse_args()

    agents = {}
    chosen = {n: v for n, v in VARIANTS.items() if not args.only or n == "drqv2" or n in args.only}
    for name, variant in chosen.items():
        torch.manual_seed(0)
        cfg = load_config([f"agent={name.split()[0]}", f"precision={args.precision}", f"batch_size={args.batch_size}",
                           *variant, *args.overrides])
        agents[name] = make_agent(cfg, OBS_SHAPE, torch.uint8, ACTION_DIM, "cpu")
    window = max(agent.window for agent in agents.values())
    batch = make_batch(args.batch_size, window, torch.Generator().manual_seed(0))
    for agent in agents.values():
        for _ in range(args.warmup):
            agent.update(batch, STEP)

    times = {name: [] for name in agents}
    for _ in range(args.repeats):
        for name, agent in agents.items():
            times[name].append(timed_update(agent, batch))
    best = {name: min(v) for name, v in times.items()}
    median = {name: sorted(v)[len(v) // 2] for name, v in times.items()}

    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; batch {args.batch_size}, obs "
          f"{'x'.join(map(str, OBS_SHAPE))} uint8, {args.precision}, best of {args.repeats} interleaved rounds"
          + (f"; overrides: {' '.join(args.overrides)}" if args.overrides else ""))
    print(f"{'update':<21}{'encoder step':<14}{'best ms':>10}{'median ms':>11}{'/ drqv2':>10}{'target':>9}")
    targets = {"srl": "<= 1.15", "drm": "<= 1.1", **dict.fromkeys(("mico", "simsr", "rap", "deepmdp"), "<= 1.25")}
    for name, agent in agents.items():
        step = agent.encoder_step if len(agent.objectives) else "-"
        print(f"{name:<21}{step:<14}{best[name] * 1e3:>10.1f}{median[name] * 1e3:>11.1f}{best[name] / best['drqv2']:>10.3f}"
              f"{targets.get(name, ''):>9}")


if __name__ == "__main__":
    main()
