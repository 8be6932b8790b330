"""The probe study's markdown tables, from the probe.json rows of its slices (and, for returns, its runs).

    python benchmarks/probe_study_tables.py task cartpole benchmarks/results/probe_study_cartpole_seed*.json
    python benchmarks/probe_study_tables.py task pendulum benchmarks/results/probe_study_pendulum_seed*.json \
        --runs runs/probe_study
    python benchmarks/probe_study_tables.py summary benchmarks/results/probe_study_*_seed*.json

``task``: a row per N_m and figure, a column per method, each cell the mean over seeds of each run's final row
with each seed's value in brackets (docs/experiments/probe-study.md); with ``--runs``, each run's final
evaluation return and its training episodes with a reward come first (from eval.csv and train.csv).
``summary``: the README's table, a row per method, each cell the mean over seeds and over N_m = 2 and 3 (the
settings with distractors), cartpole / pendulum.
``compare``: one N_m of a task, a row per figure and method: the mean over seeds with its exact 95% bootstrap
interval, and its difference from the method ``--against`` names with Welch's interval, the exact permutation p
and the pages' verdict (srl.analysis.stats), for a slice probed on one pool of states (RevBis' slice):

    python benchmarks/probe_study_tables.py compare cartpole benchmarks/results/probe_study_revbis_cartpole.json \
        --nm 2 --against revbis --runs runs/probe_study
"""

import argparse
import math
from pathlib import Path

from srl.analysis.runs import read_evals
from srl.analysis.stats import bootstrap_interval, compare, method_line
from srl.probe import run as probe

AGENTS = {"drqv2": "SAC alone (none)", "srl": "SRL", "dbc": "DBC", "kemertas": "Kemertas", "mico": "MICo",
          "simsr": "SimSR", "rap": "RAP", "deepmdp": "DeepMDP", "revbis": "RevBis"}
METRICS = [("task_r2", "task R^2"), ("leakage_r2", "distractor leakage R^2"),
           ("effective_rank", "effective rank (of 50)"), ("spread", "spread"), ("state_alignment", "state alignment"),
           ("value_alignment", "value alignment")]
SUMMARY = ["task_r2", "leakage_r2", "effective_rank", "spread", "value_alignment"]


def final_rows(paths):
    """{(method, seed): the latent's figures at the run's latest frame} over every probe.json given."""
    return {(r.method, r.seed): {"run": str(r.run), "latent": r.figures["latent"]}
            for r in probe.final_rows([row for path in paths for row in probe.read_rows(path)])}


def number(metric, value):
    return "-" if value is None else f"{value:.1f}" if metric == "effective_rank" else f"{value:.2f}"


def mean_of(values, fmt):
    """The mean of the values there are, then each value in brackets ("-" where a run has none)."""
    present = [v for v in values if v is not None]
    if not present:
        return "-"
    mean = fmt(sum(present) / len(present))
    return mean if len(values) == 1 else f"{mean} ({', '.join('-' if v is None else fmt(v) for v in values)})"


def returns(run):
    """A run's final evaluation return, and its training episodes with a reward out of its training episodes."""
    final = read_evals(run / "eval.csv")[-1]["episode_reward"]
    episodes = [r["episode_reward"] for r in read_evals(run / "train.csv") if not math.isnan(r["episode_reward"])]
    return final, sum(r > 0 for r in episodes), len(episodes)


def run_dir(runs, variant, row):
    """A row's run directory under the runs directory given: its folders below the variant."""
    return Path(runs) / variant / row["run"].split(f"/{variant}/", 1)[1]


def ran(final):
    """AGENTS, less those with no row here (a method added after these runs, such as RevBis)."""
    return {a: name for a, name in AGENTS.items() if any(method.endswith(f"/{a}_sac") for method, _ in final)}


def task_table(task, paths, runs=None):
    final = final_rows(paths)
    agents = ran(final)
    seeds = sorted({seed for method, seed in final if method.startswith(f"{task}_noise_dims")})
    lines = ["| N_m | figure | " + " | ".join(agents.values()) + " |", "|---|---|" + "---|" * len(agents)]
    for n in (1, 2, 3):
        variant = f"{task}_noise_dims{n}"
        if not any((f"{variant}/{a}_sac", s) in final for a in agents for s in seeds):
            continue
        if runs is not None:  # the run's folders below the variant, under the runs directory given
            cells = {a: [returns(run_dir(runs, variant, final[(f"{variant}/{a}_sac", s)])) for s in seeds]
                     for a in agents}
            lines.append(f"| {n} | final evaluation return | " + " | ".join(
                mean_of([r for r, _, _ in cells[a]], lambda v: f"{v:.0f}" if v >= 10 else f"{v:.1f}")
                for a in agents) + " |")
            lines.append(f"| {n} | training episodes with a reward | " + " | ".join(
                ", ".join(str(k) for _, k, _ in cells[a]) + f" of {cells[a][0][2]}" for a in agents) + " |")
        for metric, name in METRICS:
            if metric == "leakage_r2" and n == 1:
                continue
            values = {a: [final[(f"{variant}/{a}_sac", s)]["latent"].get(metric) for s in seeds] for a in agents}
            lines.append(f"| {n} | {name} | " + " | ".join(
                mean_of(values[a], lambda v, m=metric: number(m, v)) for a in agents) + " |")
    return "\n".join(lines)


def summary_table(paths):
    final = final_rows(paths)
    agents = ran(final)

    def mean(task, agent, metric):
        values = [row["latent"].get(metric) for (method, _), row in final.items()
                  if method in (f"{task}_noise_dims2/{agent}_sac", f"{task}_noise_dims3/{agent}_sac")]
        values = [v for v in values if v is not None]
        return sum(values) / len(values) if values else None

    names = dict(METRICS, effective_rank="effective rank")
    lines = ["| method | " + " | ".join(names[m] for m in SUMMARY) + " |", "|---|" + "---|" * len(SUMMARY)]
    for agent, name in agents.items():
        name = "Kemertas et al." if agent == "kemertas" else name
        lines.append(f"| {name} | " + " | ".join(
            " / ".join(number(m, mean(task, agent, m)) for task in ("cartpole", "pendulum")) for m in SUMMARY) + " |")
    return "\n".join(lines)


def compare_table(task, paths, n, reference, runs=None):
    """Markdown: each figure of one N_m, each method's mean [exact 95% bootstrap] and each seed's value, and its
    difference from ``reference`` with compare()'s figures; seeds without a value (a critic that gives every state
    one value) are left out of that figure's cells."""
    final = final_rows(paths)
    agents = ran(final)
    if reference not in agents:
        raise SystemExit(f"--against {reference}: no such method in these rows; they have {', '.join(agents)}")
    variant = f"{task}_noise_dims{n}"
    seeds = sorted({seed for method, seed in final if method.startswith(f"{variant}/")})
    if not seeds:
        raise SystemExit(f"no rows of {variant} in these files")
    figures = {metric: {a: [final[(f"{variant}/{a}_sac", s)]["latent"].get(metric) for s in seeds
                            if (f"{variant}/{a}_sac", s) in final] for a in agents}
               for metric, _ in METRICS if not (metric == "leakage_r2" and n == 1)}
    names = dict(METRICS)
    if runs is not None:
        figures = {"return": {a: [returns(run_dir(runs, variant, final[(f"{variant}/{a}_sac", s)]))[0] for s in seeds
                              if (f"{variant}/{a}_sac", s) in final] for a in agents}, **figures}
        names["return"] = "final evaluation return"
    lines = [f"| figure | method | seeds | mean [95%] | per seed | {AGENTS[reference]} minus it | Welch 95% | p | "
             "verdict |", "|---|---|---|---|---|---|---|---|---|"]
    bootstraps = set()
    for metric, cells in figures.items():
        fmt = (lambda v: f"{v:.1f}") if metric in ("effective_rank", "return") else (lambda v: f"{v:.2f}")
        ours = [v for v in cells[reference] if v is not None]
        for agent, values in cells.items():
            values = [v for v in values if v is not None]
            if not values:
                continue
            mean = sum(values) / len(values)
            if len(values) > 1:
                low, high, how = bootstrap_interval(values)
                bootstraps.add(how)
                cell = f"{fmt(mean)} [{fmt(low)}, {fmt(high)}]"
            else:
                cell = fmt(mean)
            row = f"| {names[metric]} | {AGENTS[agent]} | {len(values)} | {cell} | {' '.join(fmt(v) for v in values)} |"
            if agent == reference or len(values) < 2 or len(ours) < 2:
                lines.append(row + " - | - | - | - |")
                continue
            c = compare(ours, values)
            lines.append(row + f" {'+' if c.difference >= 0 else '-'}{fmt(abs(c.difference))} | "
                         f"[{fmt(c.welch[0])}, {fmt(c.welch[1])}] | {c.p:.2g} | {c.verdict()} |")
    return "\n".join([f"{task}, N_m = {n}, seeds {', '.join(map(str, seeds))}: the latent's figures at the end of "
                      "training. Means: " + "; ".join(sorted(bootstraps)) + ". " + method_line(), ""] + lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="table", required=True)
    task = sub.add_parser("task", help="a task's table over N_m and methods")
    task.add_argument("task", choices=["cartpole", "pendulum"])
    task.add_argument("json", nargs="+")
    task.add_argument("--runs", help="the grid's runs directory (runs/probe_study), for the returns rows")
    summary = sub.add_parser("summary", help="the README's table")
    summary.add_argument("json", nargs="+")
    against = sub.add_parser("compare", help="one N_m: means with intervals, differences from one method")
    against.add_argument("task", choices=["cartpole", "pendulum"])
    against.add_argument("json", nargs="+")
    against.add_argument("--nm", type=int, default=2, help="the setting: N_m (default 2)")
    against.add_argument("--against", default="revbis", help="the method the differences are taken from")
    against.add_argument("--runs", help="the grid's runs directory, for the final evaluation return")
    args = parser.parse_args()
    if args.table == "task":
        print(task_table(args.task, args.json, args.runs))
    elif args.table == "compare":
        print(compare_table(args.task, args.json, args.nm, args.against, args.runs))
    else:
        print(summary_table(args.json))


if __name__ == "__main__":
    main()
