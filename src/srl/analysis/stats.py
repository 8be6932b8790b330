"""Aggregate scores across tasks with rliable (Agarwal et al. 2021): IQM, median, mean and optimality gap with
stratified-bootstrap confidence intervals, and performance profiles.

Each run gives one score on a [0, 1] scale its suite defines, so tasks can be pooled:

    dmc        episode_reward / 1000   (a step pays at most 1, an episode is 1000 frames)
    gym        episode_reward / 200    (Kemertas et al.'s tasks: at most 1 per step, 200 steps)
    metaworld  success_rate            (any-step success, README "Suites")
    adroit     goal_held_rate          (DrM's criterion)

taken at the last evaluation (``final``), the mean of the last three (``last3``) or the run's best (``best``).
rliable wants a (seeds x tasks) matrix per method: a method whose tasks have different numbers of seeds uses the
lowest seeds that every task has, and says so.

Two methods on one task are compared by ``compare`` (``srl stats --against``, the page scripts): the difference
of mean scores with three figures, each for what the others cannot do on a handful of seeds.

    bootstrap    the percentile interval of mean(a*) - mean(b*), each group resampled on its own. Exact where
                 the distinct resamples are few (each multiset of a group's seeds weighted by its multinomial
                 count: 10 per group of 3, 729 equally likely pairs of resamples at 3 against 3); else
                 ``reps`` draws from a stated seed. It undercovers on few seeds (docs/results.md).
    Welch        the t interval with Welch-Satterthwaite degrees of freedom (no equal variances assumed).
    permutation  the exact two-sided p of |mean(a) - mean(b)| over every split of the pooled seeds into the
                 two group sizes (C(n + m, n) of them; C(6, 3) = 20, so 3 seeds a side cannot go below
                 p = 2/20 = 0.1, where the observed split's mirror is as extreme; 3 against 2 can reach
                 1/10); ``reps`` random splits where there are too many.

Where every seed of one method is matched with a seed of the other (both start from the same weights and probe
the same states), ``compare_paired`` asks the same question of the per-seed differences d = a - b instead: the
exact bootstrap of mean(d), the paired t interval (n - 1 degrees of freedom) and the exact sign-flip p (every one
of the 2^n sign patterns of d; 5 pairs cannot go below p = 2/32 = 0.0625, so the pages' rule never separates
them; where a seed's start dominates a figure the pairing tends to narrow the interval, and buys no verdict).

``separated`` is the rule the pages use: Welch's interval excludes 0 and the permutation p is at most 0.05.
A difference that is not separated is said to be "not separated", never "level" or "matched": equivalence
is claimed only by ``equivalent``, two one-sided Welch tests against a margin written down before the seeds.
"""

import itertools
import math
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from srl.errors import UserError

PROTOCOLS = ("final", "last3", "best")
LEVEL = 0.95
ALPHA = 0.05  # the permutation p at or below which a difference may be called separated
EXACT_LIMIT = 1_000_000  # enumerate resample pairs and splits exactly up to this many
REPS = 20_000  # random resamples or splits beyond it

SCORES = {"dmc": ("episode_reward", 1000.0), "gym": ("episode_reward", 200.0),
          "metaworld": ("success_rate", 1.0), "adroit": ("goal_held_rate", 1.0)}
METRIC_NAMES = ("IQM", "Median", "Mean", "Optimality gap")


def protocol_value(values, protocol):
    """One run's number from its evaluation curve: the last value, the mean of the last three (of as many as
    there are, where fewer), or the best."""
    if protocol not in PROTOCOLS:
        raise UserError(f"--protocol {protocol} is not one of {', '.join(PROTOCOLS)}")
    if protocol == "best":
        return max(values)
    return float(np.mean(values[-3:])) if protocol == "last3" else values[-1]


def run_score(run, protocol):
    column, scale = SCORES[run.task.partition("/")[0]]
    _, values = run.curve(column)
    if not values:
        return None
    return protocol_value(values, protocol) / scale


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


def _counts(n):
    """Every multiset of n draws from n seeds as a count vector, with its multinomial weight (resamples giving it)."""
    rows = []
    for cut in itertools.combinations(range(2 * n - 1), n - 1):  # stars and bars
        edges = (-1, *cut, 2 * n - 1)
        rows.append([edges[k + 1] - edges[k] - 1 for k in range(n)])
    counts = np.array(rows, dtype=np.int64)
    weights = np.array([math.factorial(n) // math.prod(math.factorial(c) for c in row) for row in rows], dtype=np.int64)
    return counts, weights


def _weighted_quantiles(values, weights, qs):
    """The inverted-CDF quantiles of a weighted discrete distribution: the smallest value whose cumulative weight
    reaches q of the total (numpy's method="inverted_cdf" on the values repeated by their weights)."""
    order = np.argsort(values, kind="stable")
    values, cumulative = values[order], np.cumsum(weights[order])
    total = cumulative[-1]
    return [float(values[np.searchsorted(cumulative, q * total - 1e-9 * total, side="left")]) for q in qs]


def _distinct_resamples(n):
    return math.comb(2 * n - 1, n)


def bootstrap_interval(a, b=None, level=LEVEL, reps=REPS, seed=0):
    """(low, high, method) of the percentile bootstrap of mean(a) (or mean(a) - mean(b)), each group resampled on
    its own; exact where the distinct resample pairs number at most EXACT_LIMIT."""
    groups = [np.asarray(g, dtype=float) for g in ((a,) if b is None else (a, b))]
    qs = ((1 - level) / 2, (1 + level) / 2)
    if math.prod(_distinct_resamples(g.size) for g in groups) <= EXACT_LIMIT:
        parts = []
        for g in groups:
            counts, weights = _counts(g.size)
            parts.append((counts @ g / g.size, weights))
        values, weights = parts[0]
        if b is not None:
            (vb, wb) = parts[1]
            values = (values[:, None] - vb[None, :]).ravel()
            weights = (weights[:, None] * wb[None, :]).ravel()
        total = math.prod(g.size ** g.size for g in groups)
        low, high = _weighted_quantiles(values, weights, qs)
        return low, high, f"exact bootstrap ({total:,} equally likely resamples)"
    rng = np.random.default_rng(seed)
    draws = sum((-1) ** k * rng.choice(g, (reps, g.size)).mean(1) for k, g in enumerate(groups))
    low, high = np.quantile(draws, qs, method="inverted_cdf")
    return float(low), float(high), f"bootstrap ({reps:,} resamples, seed {seed})"


def _welch(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size < 2 or b.size < 2:
        raise UserError("Welch's interval needs at least 2 seeds a side")
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    se = math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va ** 2 / (a.size - 1) + vb ** 2 / (b.size - 1)) if se > 0 else math.inf
    return a.mean() - b.mean(), se, df


def welch_interval(a, b, level=LEVEL):
    """(low, high) of Welch's t interval for mean(a) - mean(b); a point where neither group varies."""
    from scipy import stats

    diff, se, df = _welch(a, b)
    half = stats.t.ppf((1 + level) / 2, df) * se if se > 0 else 0.0
    return float(diff - half), float(diff + half)


def permutation_p(a, b, reps=REPS, seed=0):
    """(p, method): the two-sided permutation p of |mean(a) - mean(b)|, over every split of the pooled values into
    groups of the two sizes (the observed one included) where there are at most EXACT_LIMIT, else ``reps``
    random splits (with the observed one counted, so p > 0)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    pooled, n = np.concatenate([a, b]), a.size
    observed = abs(a.mean() - b.mean())
    tolerance = 1e-9 * (1 + np.abs(pooled).max())  # ties are as extreme: splits equal in exact arithmetic
    total = pooled.sum()
    splits = math.comb(pooled.size, n)
    if splits <= EXACT_LIMIT:
        picked = np.array(list(itertools.combinations(range(pooled.size), n)))
        sums = pooled[picked].sum(1)
        diffs = np.abs(sums / n - (total - sums) / b.size)
        return float(np.mean(diffs >= observed - tolerance)), f"exact permutation ({splits:,} splits)"
    rng = np.random.default_rng(seed)
    sums = np.array([pooled[rng.permutation(pooled.size)[:n]].sum() for _ in range(reps)])
    hits = np.sum(np.abs(sums / n - (total - sums) / b.size) >= observed - tolerance)
    return float((hits + 1) / (reps + 1)), f"permutation ({reps:,} random splits, seed {seed})"


def paired_t_interval(d, level=LEVEL):
    """(low, high) of the t interval for mean(d) with n - 1 degrees of freedom; a point where d does not vary."""
    from scipy import stats

    d = np.asarray(d, dtype=float)
    if d.size < 2:
        raise UserError("a paired interval needs at least 2 matched seeds")
    se = d.std(ddof=1) / math.sqrt(d.size)
    half = stats.t.ppf((1 + level) / 2, d.size - 1) * se if se > 0 else 0.0
    return float(d.mean() - half), float(d.mean() + half)


def sign_flip_p(d, reps=REPS, seed=0):
    """(p, method): the two-sided p of |mean(d)| over every sign pattern of the per-seed differences d (the
    observed one included) where there are at most EXACT_LIMIT, else ``reps`` random patterns (the observed one
    counted, so p > 0). Under no difference each pair's two runs could have been either way round."""
    d = np.asarray(d, dtype=float)
    observed = abs(d.mean())
    tolerance = 1e-9 * (1 + np.abs(d).max())
    patterns = 2 ** d.size
    if patterns <= EXACT_LIMIT:
        signs = 1 - 2 * ((np.arange(patterns)[:, None] >> np.arange(d.size)) & 1)
        return (float(np.mean(np.abs(signs @ d) / d.size >= observed - tolerance)),
                f"exact sign flip ({patterns:,} patterns)")
    rng = np.random.default_rng(seed)
    signs = rng.choice([-1.0, 1.0], (reps, d.size))
    hits = np.sum(np.abs(signs @ d) / d.size >= observed - tolerance)
    return float((hits + 1) / (reps + 1)), f"sign flip ({reps:,} random patterns, seed {seed})"


def equivalent(a, b, margin, alpha=ALPHA):
    """(equivalent, p): two one-sided Welch tests (TOST) of |mean(a) - mean(b)| < margin; p is the larger
    one-sided p, and the two are equivalent within +-margin where it is below alpha (equivalently, the
    1 - 2 alpha Welch interval lies inside (-margin, margin))."""
    from scipy import stats

    if margin <= 0:
        raise UserError(f"an equivalence margin must be positive, not {margin}")
    diff, se, df = _welch(a, b)
    if se == 0:
        p = 0.0 if abs(diff) < margin else 1.0
    else:
        p = max(stats.t.sf((diff + margin) / se, df), stats.t.cdf((diff - margin) / se, df))
    return bool(p < alpha), float(p)


@dataclass
class Comparison:
    """mean(a) - mean(b) with the three figures of the module's docstring."""

    difference: float
    bootstrap: tuple  # (low, high)
    bootstrap_method: str
    welch: tuple  # (low, high)
    p: float  # the permutation p
    p_method: str
    seeds: tuple  # (len(a), len(b))
    paired: bool = False  # compare_paired's: ``welch`` holds the paired t interval, ``p`` the sign-flip p

    @property
    def separated(self):
        return (self.welch[0] > 0 or self.welch[1] < 0) and self.p <= ALPHA

    def verdict(self):
        if self.separated:
            return "separated"
        # the observed split's mirror is as extreme only where the groups are of one size
        n, m = self.seeds
        floor = 2 / 2 ** n if self.paired else (2 if n == m else 1) / math.comb(n + m, n)
        return "not separated" + (f" (p cannot go below {floor:.2g} at these seeds)" if floor > ALPHA else "")

    def text(self, digits=0):
        f = f"{{:+.{digits}f}}"
        g = f"{{:.{digits}f}}"
        return (f"{f.format(self.difference)}, bootstrap [{g.format(self.bootstrap[0])}, {g.format(self.bootstrap[1])}],"
                f" {'paired t' if self.paired else 'Welch'} [{g.format(self.welch[0])}, {g.format(self.welch[1])}],"
                f" p = {self.p:.3g}")


def compare(a, b, reps=REPS, seed=0):
    """The Comparison of two groups of per-seed scores (independent seeds: no pairing)."""
    if len(a) < 2 or len(b) < 2:
        raise UserError(f"a comparison needs at least 2 seeds a side, not {len(a)} against {len(b)}")
    low, high, how = bootstrap_interval(a, b, reps=reps, seed=seed)
    p, p_how = permutation_p(a, b, reps=reps, seed=seed)
    return Comparison(float(np.mean(a) - np.mean(b)), (low, high), how, welch_interval(a, b), p, p_how,
                      (len(a), len(b)))


def compare_paired(a, b, reps=REPS, seed=0):
    """The Comparison of matched per-seed scores (a[k] and b[k] of one seed), on the differences a - b."""
    if len(a) != len(b):
        raise UserError(f"a paired comparison matches seed with seed, not {len(a)} against {len(b)}")
    if len(a) < 2:
        raise UserError(f"a paired comparison needs at least 2 matched seeds, not {len(a)}")
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    low, high, how = bootstrap_interval(d, reps=reps, seed=seed)
    p, p_how = sign_flip_p(d, reps=reps, seed=seed)
    return Comparison(float(d.mean()), (low, high), how, paired_t_interval(d), p, p_how, (len(a), len(b)), True)


def method_line():
    """The sentence a page puts under a table of comparisons."""
    return ("Differences: the exact percentile bootstrap where resamples are few, Welch's t interval and the exact "
            "permutation p (srl.analysis.stats); separated where Welch's 95% interval excludes 0 and p <= 0.05, "
            "which 3 seeds a side cannot reach (p >= 0.1).")


def against(matrices, tasks, reference, seed=0):
    """Markdown: each method's difference from ``reference`` on each task, in the task's own return (the
    normalised score times its suite's scale), with ``compare``'s three figures and the pages' verdict."""
    if reference not in matrices:
        raise UserError(f"--against {reference}: no such method here; the methods are {', '.join(matrices)}")
    lines = ["", f"Differences from {reference} per task (mean over seeds, in the task's return): the exact "
             "percentile bootstrap interval where resamples are few, Welch's 95% t interval, the exact two-sided "
             "permutation p; separated where Welch's interval excludes 0 and p <= 0.05.", "",
             "| method | task | seeds | difference | bootstrap 95% | Welch 95% | permutation p | verdict |",
             "|---|---|---|---|---|---|---|---|"]
    methods = set()
    for method in matrices:
        if method == reference:
            continue
        for k, task in enumerate(tasks):
            scale = SCORES[task.partition("/")[0]][1]
            ours, theirs = matrices[method][:, k] * scale, matrices[reference][:, k] * scale
            if len(ours) < 2 or len(theirs) < 2:
                lines.append(f"| {method} | {task} | {len(ours)} / {len(theirs)} | - | - | - | - | too few seeds |")
                continue
            c = compare(ours, theirs, seed=seed)
            digits = 0 if scale > 1 else 3
            methods.add(c.bootstrap_method)
            lines.append(f"| {method} | {task} | {len(ours)} / {len(theirs)} | {c.difference:+.{digits}f} | "
                         f"[{c.bootstrap[0]:.{digits}f}, {c.bootstrap[1]:.{digits}f}] | "
                         f"[{c.welch[0]:.{digits}f}, {c.welch[1]:.{digits}f}] | {c.p:.3g} | {c.verdict()} |")
    lines += ["", "Bootstrap: " + "; ".join(sorted(methods)) + "." if methods else ""]
    return "\n".join(lines) + "\n"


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
