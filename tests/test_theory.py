"""Exact bisimulation metrics on finite MDPs and the paper's Lemma 4.3 / Theorems 4.4-4.5, against independent
computations (vertex enumeration, closed forms, per-pair LPs, Neumann series)."""

import itertools
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from srl.bisim import finite, theory
from srl.bisim.finite import (bisim_operator, chain_of, constant_margin, contraction_ratio, fixed_point, random_mdp,
                              random_metric, random_policy, reward_gap, slack_margin, value, w1)
from srl.bisim.wasserstein import _check_distributions

GAMMA = 0.9


def w1_brute_force(p, q, d, max_support=3):
    """W_1(d)(p, q) by enumerating every vertex of the transportation polytope (tiny supports): an oracle with no LP solver.

    With ``a = |supp p|`` and ``b = |supp q|`` the couplings live on the a x b cells of the supports; every vertex is
    the unique solution of the marginal equations on a set of ``a + b - 1`` cells (a spanning tree of the bipartite
    support graph). The minimum of ``sum C d`` over the nonnegative such solutions is W_1, because a linear function
    attains its minimum over a polytope at a vertex. No LP solver involved.
    """
    p, q, d = (np.asarray(x, dtype=float) for x in (p, q, d))
    n = d.shape[0]
    _check_distributions(p, q, n)
    rows, cols = np.flatnonzero(p > 0), np.flatnonzero(q > 0)
    a, b = len(rows), len(cols)
    if max(a, b) > max_support:
        raise ValueError(f"brute force is for supports of at most {max_support} states")
    cells = list(itertools.product(range(a), range(b)))
    rhs = np.r_[p[rows], q[cols]]
    best = math.inf
    for basis in itertools.combinations(range(len(cells)), a + b - 1):
        A = np.zeros((a + b, a + b - 1))
        for column, cell in enumerate(basis):
            k, l = cells[cell]
            A[k, column] = A[a + l, column] = 1.0
        if np.linalg.matrix_rank(A) < a + b - 1:
            continue  # the cells contain a cycle: not a basis
        x = np.linalg.lstsq(A, rhs, rcond=None)[0]
        if np.abs(A @ x - rhs).max() > 1e-10 or x.min() < -1e-12:
            continue  # not a feasible vertex
        cost = sum(x[column] * d[rows[cells[cell][0]], cols[cells[cell][1]]] for column, cell in enumerate(basis))
        best = min(best, cost)
    return best


def on_support(rng, n, size):
    """A random distribution on n states supported on exactly `size` of them."""
    p = np.zeros(n)
    p[rng.choice(n, size, replace=False)] = rng.dirichlet(np.ones(size))
    return p


def random_coupling(rng, p, q, sweeps=200):
    """A random feasible coupling of p and q (iterative proportional fitting of a random positive matrix)."""
    C = rng.uniform(0.1, 1.0, (len(p), len(q))) * (p[:, None] > 0) * (q[None, :] > 0)
    for _ in range(sweeps):
        C *= np.divide(p, C.sum(1), out=np.zeros_like(p), where=C.sum(1) > 0)[:, None]
        C *= np.divide(q, C.sum(0), out=np.zeros_like(q), where=C.sum(0) > 0)[None, :]
    return C


def random_chain(rng, family, n=5, m=3):
    return chain_of(random_mdp(n, m, rng, family), random_policy(n, m, rng))


# ------------------------------------------------------------------------------------------------ Wasserstein-1

@pytest.mark.parametrize("sizes", [(2, 2), (2, 3), (3, 2), (3, 3), (1, 3)])
def test_w1_equals_brute_force_vertex_enumeration(sizes):
    rng = np.random.default_rng(sum(sizes))
    for _ in range(15):
        d = random_metric(5, rng)
        p, q = on_support(rng, 5, sizes[0]), on_support(rng, 5, sizes[1])
        assert w1(p, q, d) == pytest.approx(w1_brute_force(p, q, d), abs=1e-9)


def test_brute_force_two_by_two_closed_form():
    """2 x 2 supports: couplings are C = [[t, p0 - t], [q0 - t, 1 - p0 - q0 + t]], the cost is linear in t, so the
    optimum is at an end of [max(0, p0 + q0 - 1), min(p0, q0)]."""
    rng = np.random.default_rng(1)
    for _ in range(30):
        d = rng.uniform(0, 1, (2, 2))
        p0, q0 = rng.uniform(size=2)
        cost = lambda t: t * d[0, 0] + (p0 - t) * d[0, 1] + (q0 - t) * d[1, 0] + (1 - p0 - q0 + t) * d[1, 1]  # noqa
        expected = min(cost(max(0.0, p0 + q0 - 1)), cost(min(p0, q0)))
        p, q = np.array([p0, 1 - p0]), np.array([q0, 1 - q0])
        assert w1_brute_force(p, q, d) == pytest.approx(expected, abs=1e-12)
        assert w1(p, q, d) == pytest.approx(expected, abs=1e-9)


def test_w1_with_discrete_metric_is_total_variation():
    rng = np.random.default_rng(2)
    d = 1.0 - np.eye(7)
    for _ in range(20):
        p, q = rng.dirichlet(np.ones(7)), rng.dirichlet(np.full(7, 0.3))
        assert w1(p, q, d) == pytest.approx(0.5 * np.abs(p - q).sum(), abs=1e-9)
    assert w1(p, p, d) == pytest.approx(0.0, abs=1e-12)


def test_w1_on_a_line_is_the_cdf_distance():
    """For d(k, l) = |x_k - x_l| with sorted x: W_1 = sum_k |F_p(k) - F_q(k)| (x_{k+1} - x_k)."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = np.sort(rng.uniform(0, 5, 8))
        p, q = rng.dirichlet(np.ones(8)), rng.dirichlet(np.ones(8))
        expected = np.sum(np.abs(np.cumsum(p) - np.cumsum(q))[:-1] * np.diff(x))
        assert w1(p, q, np.abs(x[:, None] - x[None, :])) == pytest.approx(expected, abs=1e-9)


def test_w1_is_attained_by_a_coupling_and_below_every_other():
    rng = np.random.default_rng(4)
    for _ in range(10):
        d = random_metric(6, rng)
        p, q = rng.dirichlet(np.ones(6)), rng.dirichlet(np.ones(6))
        value_, C = w1(p, q, d, return_coupling=True)
        assert C.min() >= -1e-12 and np.allclose(C.sum(1), p, atol=1e-10) and np.allclose(C.sum(0), q, atol=1e-10)
        assert np.sum(C * d) == pytest.approx(value_, abs=1e-12)
        for _ in range(5):
            assert np.sum(random_coupling(rng, p, q) * d) >= value_ - 1e-9
        for k in range(6):  # Kantorovich duality: f = d(., k) is 1-Lipschitz, so W_1 >= |E_p f - E_q f|
            assert value_ >= abs(d[:, k] @ (p - q)) - 1e-9


@pytest.mark.parametrize("symmetric", [True, False])
def test_w1_matrix_matches_one_lp_per_pair(symmetric):
    rng = np.random.default_rng(5)
    chain = random_chain(rng, "dense", n=5)
    d = random_metric(5, rng) if symmetric else rng.uniform(0, 1, (5, 5))
    W = chain.w1_matrix(d)
    expected = np.array([[w1(chain.P[i], chain.P[j], d) for j in range(5)] for i in range(5)])
    np.testing.assert_allclose(W, expected, atol=1e-9)


# ------------------------------------------------------------------------------------------------- the metrics

def test_value_is_the_discounted_sum_of_rewards():
    rng = np.random.default_rng(6)
    chain = random_chain(rng, "dense")
    series, Pt = np.zeros(5), np.eye(5)
    for t in range(400):
        series += GAMMA**t * Pt @ chain.r
        Pt = Pt @ chain.P
    np.testing.assert_allclose(value(chain.P, chain.r, GAMMA), series, atol=1e-12)


@pytest.mark.parametrize("family", ["dense", "sparse"])
def test_d_B_is_a_symmetric_fixed_point_with_zero_diagonal(family):
    rng = np.random.default_rng(7)
    for _ in range(3):
        chain = random_chain(rng, family)
        d_B = fixed_point(chain, reward_gap(chain.r), GAMMA, tol=1e-10).d
        # F_B re-applied with independent LPs, one per ordered pair (not the batched solver that found d_B)
        again = reward_gap(chain.r) + GAMMA * np.array(
            [[w1(chain.P[i], chain.P[j], d_B) for j in range(5)] for i in range(5)])
        np.testing.assert_allclose(again, d_B, atol=1e-9)
        np.testing.assert_allclose(bisim_operator(d_B, chain.P, chain.r, GAMMA), d_B, atol=1e-9)
        np.testing.assert_array_equal(d_B, d_B.T)
        assert np.abs(np.diag(d_B)).max() < 1e-12
        assert d_B[np.triu_indices(5, 1)].min() > 0
        slow = fixed_point(chain, reward_gap(chain.r), GAMMA, tol=1e-10, method="iterate")
        np.testing.assert_allclose(slow.d, d_B, atol=1e-9)
        assert slow.iterations > 1


@pytest.mark.parametrize("method", ["howard", pytest.param("iterate", marks=pytest.mark.slow)])
def test_d_W_with_constant_margin_is_mu_over_one_minus_gamma(method):
    rng = np.random.default_rng(8)
    chain = random_chain(rng, "sparse")
    for mu_c in (0.5, 0.05):
        d_W = fixed_point(chain, constant_margin(5, mu_c), GAMMA, method=method).d
        np.testing.assert_allclose(d_W, np.full((5, 5), mu_c / (1 - GAMMA)), atol=1e-8)


def test_d_W_is_homogeneous_in_the_margin():
    """W_1(c d) = c W_1(d), so the fixed point for the margin c |dr| is c d_B; for the margin 0 it is 0."""
    rng = np.random.default_rng(9)
    chain = random_chain(rng, "dense")
    gap = reward_gap(chain.r)
    d_B = fixed_point(chain, gap, GAMMA).d
    np.testing.assert_allclose(fixed_point(chain, 0.3 * gap, GAMMA).d, 0.3 * d_B, atol=1e-9)
    np.testing.assert_array_equal(fixed_point(chain, np.zeros((5, 5)), GAMMA).d, np.zeros((5, 5)))


def test_contraction_ratio_is_at_most_gamma_and_attained():
    rng = np.random.default_rng(10)
    ratios = []
    for family in ("dense", "sparse"):
        for _ in range(4):
            chain = random_chain(rng, family)
            eps = slack_margin(chain.r, rng)
            for _ in range(3):
                d1, d2 = random_metric(5, rng), random_metric(5, rng)
                ratios.append(contraction_ratio(d1, d2, chain, eps, GAMMA))
                ratios.append(contraction_ratio(d1, d1 + 0.1 * d2, chain, eps, GAMMA))
            d1 = random_metric(5, rng)
            assert contraction_ratio(d1, d1 + 0.7, chain, eps, GAMMA) == pytest.approx(GAMMA, abs=1e-9)
    assert max(ratios) <= GAMMA + 1e-9
    assert min(ratios) > 0


def test_sparse_family_satisfies_assumption_a1():
    rng = np.random.default_rng(11)
    for _ in range(20):
        mdp = random_mdp(6, 3, rng, "sparse", c1=0.1)
        assert np.count_nonzero(mdp.R) == 1 and mdp.R.max() == pytest.approx(0.1)
        r = finite.induced(mdp, random_policy(6, 3, rng))[1]
        assert r.max() <= 0.1 and reward_gap(r).max() <= 2 * 0.1 <= 0.5


# ------------------------------------------------------------------------------------------------ the theorems

@pytest.mark.parametrize("family", ["dense", "sparse"])
def test_theorems_hold_with_valid_margins(family):
    rng = np.random.default_rng(12)
    upper = np.triu_indices(6, 1)
    for _ in range(8):
        chain = random_chain(rng, family, n=6)
        gap = reward_gap(chain.r)
        V = value(chain.P, chain.r, GAMMA)
        d_B = fixed_point(chain, gap, GAMMA).d
        margins = [slack_margin(chain.r, rng), gap, constant_margin(6, 0.5 if family == "sparse" else 1.0)]
        for eps in margins:
            assert np.all(eps >= gap)  # the condition of the theorems
            d_W = fixed_point(chain, eps, GAMMA).d
            assert np.all(np.abs(V[:, None] - V[None, :])[upper] <= d_W[upper] + 1e-7)  # Theorem 4.4
            assert np.all(d_B[upper] <= d_W[upper] + 1e-7)  # Theorem 4.5
        assert np.any(d_W[upper] > d_B[upper] + 1e-3)  # the slack margin made d_W strictly larger somewhere


@pytest.mark.parametrize("family", ["dense", "sparse"])
def test_theorems_fail_when_the_margin_is_below_the_reward_gap(family):
    rng = np.random.default_rng(13)
    upper = np.triu_indices(6, 1)
    fails_44 = fails_45 = 0
    for _ in range(5):
        chain = random_chain(rng, family, n=6)
        gap = reward_gap(chain.r)
        V = value(chain.P, chain.r, GAMMA)
        d_B = fixed_point(chain, gap, GAMMA).d
        d_W = fixed_point(chain, 0.3 * gap, GAMMA).d
        fails_44 += np.any(np.abs(V[:, None] - V[None, :])[upper] > d_W[upper] + 1e-7)
        fails_45 += np.any(d_B[upper] > d_W[upper] + 1e-7)
    assert fails_44 >= 1 and fails_45 >= 1


def test_report_flags_a_contradiction(monkeypatch, capsys):
    """The report's exit code: 1 when a 'hold' margin breaks the condition, and when a 'must fail' one cannot fail."""
    original = theory.settings_for

    def mislabelled(family, **kwargs):
        settings = original(family, **kwargs)
        bad = theory.Setting("0.3*|dr| labelled hold", "hold", lambda r, rng: 0.3 * reward_gap(r))
        toothless = theory.Setting("|dr| labelled must fail", "must fail", lambda r, rng: reward_gap(r))
        return settings + [bad, toothless]

    monkeypatch.setattr(theory, "settings_for", mislabelled)
    assert theory.report(n_mdps=2, n_states=4) == 1
    out = capsys.readouterr().out
    assert "CONTRADICTION dense '0.3*|dr| labelled hold': Theorem 4.4 fails" in out
    assert "CONTRADICTION sparse '|dr| labelled must fail': Theorem 4.5 never fails" in out
    monkeypatch.setattr(theory, "settings_for", original)
    assert theory.report(n_mdps=2, n_states=4) == 0


@pytest.mark.slow
def test_cli_theory_check_prints_the_table_and_exits_0():
    script = Path(sys.executable).with_name("srl")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "srl.cli"]
    done = subprocess.run(command + ["theory", "check", "--mdps", "5"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("family"))
    assert "max ratio" in lines[header] and "Thm 4.4 pairs" in lines[header] and set(lines[header + 1]) <= {"-", " "}
    table = lines[header + 2:header + 12]
    assert [line.split()[0] for line in table] == ["dense"] * 5 + ["sparse"] * 5
    assert all(line.rstrip().endswith(" ok") for line in table)
    assert "must fail" in done.stdout and "uninformative" in done.stdout
    assert lines[-1].startswith("OK: 0 contradictions")
