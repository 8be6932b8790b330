"""The numerical check of the paper's theory on random finite MDPs (``srl theory check``): for each MDP, policy
and margin setting, the contraction of Lemma 4.3 and the bounds of Theorems 4.4 and 4.5, where their condition
holds and where it fails; then a table of the results."""

import time
from dataclasses import dataclass

import numpy as np

from srl.bisim.finite import (chain_of, constant_margin, fixed_point, random_mdp, random_metric, random_policy,
                              reward_gap, slack_margin, value)


@dataclass(frozen=True)
class Setting:
    """A margin family: ``make(r_pi, rng) -> eps`` and what the theory predicts for it."""

    name: str
    expected: str  # "hold", "uninformative" (holds, but d_W is a constant) or "must fail"
    make: object
    constant: float = None  # the mu_c of a constant margin


def settings_for(family, c1=0.1, mu_c=0.5, factor=0.3):
    """The margins checked for a family: three satisfying ``eps >= |r^pi_i - r^pi_j|`` and two violating it."""
    if family == "sparse":  # Assumption A.1 with C_1 = 0.1 gives |r_i - r_j| <= 2 C_1 <= mu_c = 0.5 (Eq. 14)
        const = Setting(f"mu_c={mu_c:g} (A.1, C1={c1:g})", "uninformative",
                        lambda r, rng: constant_margin(len(r), mu_c), mu_c)
    else:  # rewards in [0, 1]: |r_i - r_j| <= 1, so the smallest constant margin that is always valid is 1
        const = Setting("mu_c=1 (r in [0,1])", "uninformative", lambda r, rng: constant_margin(len(r), 1.0), 1.0)
    return [
        Setting("|dr|+slack", "hold", lambda r, rng: slack_margin(r, rng)),
        Setting("|dr| (d_W=d_B)", "hold", lambda r, rng: reward_gap(r)),
        const,
        Setting(f"{factor:g}*|dr|", "must fail", lambda r, rng: factor * reward_gap(r)),
        Setting("0", "must fail", lambda r, rng: np.zeros((len(r), len(r)))),
    ]


@dataclass
class Row:
    """The aggregate of one (family, margin) setting over the MDPs; pair counts are over the pairs i < j."""

    family: str
    setting: Setting
    n_mdps: int = 0
    max_ratio: float = 0.0
    tight_error: float = 0.0  # max |ratio - gamma| for d2 = d1 + c, where Lemma 4.3's bound is attained
    pairs: int = 0
    held_44: int = 0
    held_45: int = 0
    mdps_failing_44: int = 0
    mdps_failing_45: int = 0
    mdps_condition: int = 0  # MDPs whose margin satisfies eps >= |r_i - r_j| on every pair
    constant_error: float = 0.0  # max |d_W - mu_c / (1 - gamma)| for a constant margin
    castro_failures: int = 0  # pairs where |V_i - V_j| > d_B (Castro's bound; a solver sanity check)

    def verdict(self, gamma, ratio_tol):
        """The reasons this row contradicts the theory (an empty list when it agrees)."""
        problems = []
        if self.max_ratio > gamma + ratio_tol:
            problems.append(f"contraction ratio {self.max_ratio:.12f} > gamma = {gamma:g} (Lemma 4.3)")
        if self.tight_error > ratio_tol:
            problems.append(f"the ratio for d2 = d1 + c is off gamma by {self.tight_error:.3g} (W_1 is wrong)")
        if self.castro_failures:
            problems.append(f"{self.castro_failures} pairs with |V_i - V_j| > d_B: the solver is wrong")
        if self.setting.expected in ("hold", "uninformative"):
            if self.mdps_condition < self.n_mdps:
                problems.append("the margin does not satisfy eps >= |r_i - r_j| on every MDP (setup error)")
            if self.held_44 < self.pairs:
                problems.append(f"Theorem 4.4 fails on {self.pairs - self.held_44} pairs")
            if self.held_45 < self.pairs:
                problems.append(f"Theorem 4.5 fails on {self.pairs - self.held_45} pairs")
        else:
            if self.mdps_condition:
                problems.append(f"{self.mdps_condition} MDPs where the margin does not violate the condition")
            if not self.mdps_failing_44:
                problems.append("Theorem 4.4 never fails: the check could not detect a violation")
            if not self.mdps_failing_45:
                problems.append("Theorem 4.5 never fails: the check could not detect a violation")
        if self.setting.constant is not None and self.constant_error > 1e-7:
            problems.append(f"d_W differs from mu_c/(1-gamma) by {self.constant_error:.3g}")
        return problems


def _ratio(eps, gamma, d1, d2, W1, W2):
    """``||F_W(d1) - F_W(d2)||_inf / ||d1 - d2||_inf`` from the precomputed ``W_1(d1)``, ``W_1(d2)``."""
    return float(np.abs((eps + gamma * W1) - (eps + gamma * W2)).max() / np.abs(d1 - d2).max())


def _mdp_rng(seed, family, index):
    return np.random.default_rng([seed, ("dense", "sparse").index(family), index])


def check(n_mdps=50, n_states=6, n_actions=3, gamma=0.9, seed=0, families=("dense", "sparse"), metric_pairs=3,
          tol=1e-9, atol=1e-7):
    """Check Lemma 4.3 and Theorems 4.4/4.5 on ``n_mdps`` random MDPs per family, one random policy each.

    Per MDP and margin eps: (a) the largest ``||F_W(d1) - F_W(d2)||_inf / ||d1 - d2||_inf`` over ``metric_pairs``
    random metric pairs (two independent metrics, or a metric and a perturbation of it); (b) the pairs i < j with
    ``|V^pi(i) - V^pi(j)| <= d_W(i, j) + atol``; (c) those with ``d_B(i, j) <= d_W(i, j) + atol``. Fixed points to
    ``tol`` in the sup norm. Returns one :class:`Row` per (family, margin).
    """
    rows = []
    upper = np.triu_indices(n_states, 1)
    for family in families:
        settings = settings_for(family)
        family_rows = [Row(family, setting) for setting in settings]
        for index in range(n_mdps):
            rng = _mdp_rng(seed, family, index)
            mdp = random_mdp(n_states, n_actions, rng, family)
            chain = chain_of(mdp, random_policy(n_states, n_actions, rng))
            V = value(chain.P, chain.r, gamma)
            gap = reward_gap(chain.r)
            value_gap = np.abs(V[:, None] - V[None, :])[upper]
            d_B = fixed_point(chain, gap, gamma, tol=tol).d
            castro = int(np.sum(value_gap > d_B[upper] + atol))
            probes = []  # (d1, d2, W_1(d1), W_1(d2)): the operator's W_1 part, shared by all margins
            for k in range(metric_pairs):  # independent metrics, or a metric and a perturbation of it
                d1 = random_metric(n_states, rng)
                d2 = random_metric(n_states, rng) if k % 2 == 0 else d1 + rng.uniform(0, 0.5) * random_metric(
                    n_states, rng)
                probes.append((d1, d2, chain.w1_matrix(d1), chain.w1_matrix(d2)))
            shift = rng.uniform(0.1, 1.0)  # d2 = d1 + c attains the bound: W_1(d + c) = W_1(d) + c for any pair
            d1, W1 = probes[0][0], probes[0][2]
            tight = (d1, d1 + shift, W1, chain.w1_matrix(d1 + shift))
            for row, setting in zip(family_rows, settings):
                eps = setting.make(chain.r, rng)
                d_W = fixed_point(chain, eps, gamma, tol=tol).d
                ratio = max(_ratio(eps, gamma, *probe) for probe in probes)
                held_44 = int(np.sum(value_gap <= d_W[upper] + atol))
                held_45 = int(np.sum(d_B[upper] <= d_W[upper] + atol))
                pairs = len(value_gap)
                row.n_mdps += 1
                row.max_ratio = max(row.max_ratio, ratio)
                row.tight_error = max(row.tight_error, abs(_ratio(eps, gamma, *tight) - gamma))
                row.pairs += pairs
                row.held_44 += held_44
                row.held_45 += held_45
                row.mdps_failing_44 += held_44 < pairs
                row.mdps_failing_45 += held_45 < pairs
                row.mdps_condition += bool(np.all(eps >= gap - 1e-15))
                row.castro_failures += castro
                if setting.constant is not None:
                    row.constant_error = max(row.constant_error,
                                             float(np.abs(d_W - setting.constant / (1 - gamma)).max()))
        rows.extend(family_rows)
    return rows


def format_table(rows, gamma, ratio_tol=1e-9):
    """The rows as an aligned plain-text table."""
    header = ["family", "margin eps", "MDPs", "max ratio (<= gamma)", "Thm 4.4 pairs", "Thm 4.5 pairs",
              "MDPs failing 4.4/4.5", "expected", "verdict"]
    lines = []
    for row in rows:
        ok = not row.verdict(gamma, ratio_tol)
        lines.append([
            row.family, row.setting.name, str(row.n_mdps), f"{row.max_ratio:.9f} ({gamma:g})",
            f"{100 * row.held_44 / row.pairs:6.2f}%", f"{100 * row.held_45 / row.pairs:6.2f}%",
            f"{row.mdps_failing_44}/{row.mdps_failing_45} of {row.n_mdps}", row.setting.expected,
            "ok" if ok else "CONTRADICTION",
        ])
    widths = [max(len(r[c]) for r in [header] + lines) for c in range(len(header))]
    numeric = {2, 3, 4, 5, 6}
    fmt = lambda r: "  ".join(cell.rjust(w) if c in numeric else cell.ljust(w)  # noqa: E731
                              for c, (cell, w) in enumerate(zip(r, widths))).rstrip()
    rule = "  ".join("-" * w for w in widths)
    return "\n".join([fmt(header), rule] + [fmt(r) for r in lines])


def report(n_mdps=50, n_states=6, n_actions=3, gamma=0.9, seed=0, ratio_tol=1e-9, out=print):
    """Run :func:`check`, print the table and notes, and return an exit code.

    0 when the numbers agree with the theory; 1 when Lemma 4.3 is contradicted anywhere, when Theorem 4.4 or 4.5
    fails in a setting whose margin satisfies the condition, or when a violating setting never fails (the check
    would then be unable to fail).
    """
    if n_mdps < 1 or n_states < 2 or n_actions < 1 or not 0 < gamma < 1:
        raise ValueError("need at least 1 MDP, 2 states, 1 action and 0 < gamma < 1")
    start = time.perf_counter()
    rows = check(n_mdps=n_mdps, n_states=n_states, n_actions=n_actions, gamma=gamma, seed=seed)
    elapsed = time.perf_counter() - start
    out(f"Finite-MDP check of Lemma 4.3 and Theorems 4.4/4.5: {n_mdps} random MDPs per family, {n_states} states, "
        f"{n_actions} actions, one random policy each, gamma = {gamma:g}, seed {seed}.")
    out("Pairs are the state pairs i < j of every MDP. Thm 4.4: |V(i) - V(j)| <= d_W(i, j); Thm 4.5: d_B <= d_W "
        "(tolerance 1e-7). Ratio: max ||F_W(d1) - F_W(d2)|| / ||d1 - d2|| over random metric pairs.")
    out("")
    out(format_table(rows, gamma, ratio_tol))
    out("")
    constants = [row for row in rows if row.setting.constant is not None]
    out("Notes:")
    out("- dr = |r^pi_i - r^pi_j|. '|dr|+slack' adds random symmetric slack >= 0 (0 on the diagonal and on half the "
        "pairs); '|dr|' is the equality case, where d_W = d_B and Thm 4.5 is tight.")
    for row in constants:
        out(f"- {row.family} '{row.setting.name}': d_W = mu_c/(1-gamma) = {row.setting.constant / (1 - gamma):g} on "
            f"every pair, diagonal included (max deviation {row.constant_error:.1e}); the theorems hold but say "
            "nothing: this d_W does not depend on the MDP.")
    out("- Violating margins (below |dr| on some pairs): Thm 4.5 must fail wherever d_B > 0 (d_W <= d_B by "
        "monotonicity), Thm 4.4 on the pairs where the shrunken metric drops below |V_i - V_j|. Lemma 4.3 holds "
        "for every margin (the margin cancels in F_W(d1) - F_W(d2)).")
    castro = sum({row.family: row.castro_failures for row in rows}.values())  # the same d_B in every row
    tight = max(row.tight_error for row in rows)
    out(f"- Lemma 4.3's bound is attained: for d2 = d1 + c the ratio is gamma (max deviation {tight:.1e} over all "
        "MDPs); the column is the max over random metric pairs (independent, or one a perturbation of the other).")
    out(f"- Sanity: Castro's bound |V_i - V_j| <= d_B failed on {castro} pairs (must be 0).")
    problems = [(row, reason) for row in rows for reason in row.verdict(gamma, ratio_tol)]
    for row, reason in problems:
        out(f"CONTRADICTION {row.family} '{row.setting.name}': {reason}")
    out(f"{'FAILED' if problems else 'OK'}: {len(problems)} contradictions; {elapsed:.1f} s")
    return 1 if problems else 0
