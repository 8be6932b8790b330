"""Aggregate scores across tasks with rliable (Agarwal et al. 2021): IQM, median, mean and optimality gap with
stratified-bootstrap confidence intervals, and performance profiles.

Each run gives one score on a [0, 1] scale its suite defines, so tasks can be pooled:

    dmc        episode_reward / 1000   (a step pays at most 1, an episode is 1000 frames)
    gym        episode_reward / 200    (Kemertas et al.'s tasks: at most 1 per step, 200 steps)
    metaworld  success_rate            (any-step success, README "Suites")
    adroit     goal_held_rate          (DrM's criterion)

taken at the last evaluation (``final``) or the run's best (``best``). rliable wants a (seeds x tasks) matrix per
method: a method whose tasks have different numbers of seeds uses the lowest seeds that every task has, and
says so.
"""

from contextlib import contextmanager

import numpy as np

from srl.errors import UserError

SCORES = {"dmc": ("episode_reward", 1000.0), "gym": ("episode_reward", 200.0),
          "metaworld": ("success_rate", 1.0), "adroit": ("goal_held_rate", 1.0)}
METRIC_NAMES = ("IQM", "Median", "Mean", "Optimality gap")


def run_score(run, protocol):
    column, scale = SCORES[run.task.partition("/")[0]]
    _, values = run.curve(column)
    if not values:
        return None
    return (max(values) if protocol == "best" else values[-1]) / scale


def score_matrices(runs, protocol="final"):
    """({method: (seeds x tasks) array}, tasks, notes) over the tasks every method ran."""
    scores, unfinished = {}, 0
    for run in runs:
        unfinished += not run.finished
        value = run_score(run, protocol)
        if value is not None:
            scores.setdefault(run.method, {}).setdefault(run.task, {})[run.seed] = value
    if not scores:
        raise UserError("no run under this directory has an evaluation to score")
    tasks = sorted(set.intersection(*(set(by_task) for by_task in scores.values())))
    if not tasks:
        raise UserError("the methods under this directory share no task: pass a directory whose methods ran "
                        "the same tasks")
    matrices, notes = {}, []
    left_out = sorted(set().union(*(set(by_task) for by_task in scores.values())) - set(tasks))
    if unfinished:
        notes.append(f"{unfinished} run{'s' * (unfinished > 1)} not yet at num_train_frames, scored at the latest "
                     "evaluation")
    if left_out:
        notes.append(f"left out (not run by every method): {', '.join(left_out)}")
    for method, by_task in sorted(scores.items()):
        seeds = sorted(set.intersection(*(set(by_task[task]) for task in tasks)))
        if not seeds:
            raise UserError(f"{method} has no seed that ran every task ({', '.join(tasks)}): finish those runs "
                            "or pass a directory with fewer tasks")
        if any(len(by_task[task]) != len(seeds) for task in tasks):
            notes.append(f"{method}: seeds {', '.join(map(str, seeds))}, the ones every task has")
        matrices[method] = np.array([[by_task[task][seed] for task in tasks] for seed in seeds])
    return matrices, tasks, notes


@contextmanager
def _seeded(seed):
    """rliable 1.2.0 resamples from numpy's global generator whatever random_state it is given: seed it, and
    give the caller's state back afterwards."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def aggregate(matrices, reps=2000, seed=0):
    """({method: [IQM, median, mean, optimality gap]}, {method: (2, 4) 95% CIs}), stratified bootstrap."""
    import warnings

    from rliable import library as rly
    from rliable import metrics

    def four(scores):
        return np.array([metrics.aggregate_iqm(scores), metrics.aggregate_median(scores),
                         metrics.aggregate_mean(scores), metrics.aggregate_optimality_gap(scores)])

    with warnings.catch_warnings(), _seeded(seed):  # arch deprecates the RandomState rliable 1.2.0 passes
        warnings.simplefilter("ignore", FutureWarning)
        return rly.get_interval_estimates(matrices, four, reps=reps, random_state=np.random.RandomState(seed))


def difference_interval(a, b, reps=2000, seed=0):
    """mean(a) - mean(b) and its 95% percentile-bootstrap interval, each group resampled on its own (two methods'
    seeds are independent: no pairing)."""
    rng = np.random.default_rng(seed)
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    draws = rng.choice(a, (reps, a.size)).mean(1) - rng.choice(b, (reps, b.size)).mean(1)
    low, high = np.percentile(draws, [2.5, 97.5])
    return a.mean() - b.mean(), low, high


def report(matrices, tasks, notes, protocol, reps, seed=0):
    points, intervals = aggregate(matrices, reps, seed)
    lines = [f"Aggregate {protocol} scores over {len(tasks)} task{'s' * (len(tasks) > 1)} "
             f"({', '.join(tasks)}), normalised per suite to [0, 1] (dmc /1000, gym /200, metaworld success_rate, "
             f"adroit goal_held_rate); 95% stratified-bootstrap CIs, {reps} resamples (rliable).", "",
             "| method | runs | " + " | ".join(METRIC_NAMES) + " |", "|---" * (len(METRIC_NAMES) + 2) + "|"]
    for method in matrices:
        cells = [f"{points[method][k]:.3f} [{intervals[method][0][k]:.3f}, {intervals[method][1][k]:.3f}]"
                 for k in range(len(METRIC_NAMES))]
        lines.append(f"| {method} | {matrices[method].size} | " + " | ".join(cells) + " |")
    lines += [f"Note: {note}." for note in notes]
    return "\n".join(lines) + "\n", points, intervals


def plot_profiles(matrices, path, points, intervals, reps=2000, seed=0):
    """Performance profiles (fraction of runs above tau) and the interval estimates, in one image."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import library as rly
    from rliable import plot_utils

    taus = np.linspace(0.0, 1.0, 51)
    with _seeded(seed):
        profiles, profile_cis = rly.create_performance_profile(matrices, taus, reps=reps)
    methods = list(matrices)
    colors = dict(zip(methods, [f"C{i % 10}" for i in range(len(methods))]))
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_utils.plot_performance_profiles(profiles, taus, performance_profile_cis=profile_cis, colors=colors, ax=ax)
    ax.legend([plt.Line2D([0], [0], color=colors[m]) for m in methods], methods, fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    fig, _ = plot_utils.plot_interval_estimates(points, intervals, metric_names=list(METRIC_NAMES),
                                                algorithms=methods, colors=colors, xlabel="normalised score")
    interval_path = path.with_name(path.stem + "_intervals" + path.suffix)
    fig.savefig(interval_path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return interval_path
