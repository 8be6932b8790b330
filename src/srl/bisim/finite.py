"""Exact bisimulation metrics on finite MDPs, and a numerical check of the paper's theory.

Appendix A of the SRL paper proves, for a fixed policy pi:

* Lemma 4.3: the weak bisimulation operator
  ``F_W^pi(d)(s_i, s_j) = eps(s_i, s_j) + gamma * W_1(d)(P^pi_{s_i}, P^pi_{s_j})`` is a gamma-contraction in the
  sup norm, so it has a unique fixed point ``d_W^pi`` (whatever the margin eps);
* Theorem 4.4: ``|V^pi(s_i) - V^pi(s_j)| <= d_W^pi(s_i, s_j)``;
* Theorem 4.5: ``d_B^pi(s_i, s_j) <= d_W^pi(s_i, s_j)``, where ``d_B^pi`` is the fixed point of the pi-bisimulation
  operator ``F_B^pi(d)(s_i, s_j) = |r^pi_{s_i} - r^pi_{s_j}| + gamma * W_1(d)(P^pi_{s_i}, P^pi_{s_j})``;

the theorems under the condition ``eps(s_i, s_j) >= |r^pi_{s_i} - r^pi_{s_j}|`` for every pair (which the paper
obtains from Assumption A.1, ``E_{a~pi} r(s, a) <= C_1`` before success, and ``C_1 <= mu_c / 2``).

Everything here is exact up to floating point and LP tolerances: W_1 is a linear program over couplings solved by
HiGHS, V^pi a linear solve, the metrics fixed points of the operators. :func:`report` runs the check on random
finite MDPs and prints a table (``srl theory check``). Pure numpy/scipy; nothing here touches the agents.

Shapes: ``n`` states, ``m`` actions; ``P[s, a, s']``, ``R[s, a]``, ``pi[s, a]``, ``P^pi[s, s']``, ``r^pi[s]``, and
metrics, margins and ground costs are ``(n, n)`` arrays indexed by ``(s_i, s_j)``.
"""

import itertools
import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sparse
from scipy.optimize import linprog

# Dual simplex without presolve: faster on these small, structured transportation LPs; tight tolerances so that
# W_1 is exact to ~1e-10 (the defaults are 1e-7).
HIGHS = {"presolve": False, "primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


# --------------------------------------------------------------------------------------------- random finite MDPs

@dataclass(frozen=True)
class FiniteMDP:
    """A finite MDP: ``P[s, a, s'] = P(s' | s, a)`` (rows sum to 1) and the expected reward ``R[s, a] = E r(s, a)``."""

    P: np.ndarray
    R: np.ndarray
    family: str = "custom"

    @property
    def n(self):
        return self.P.shape[0]

    @property
    def m(self):
        return self.P.shape[1]


def dense_mdp(n, m, rng, alpha=1.0):
    """Dense family: ``P(.|s, a) ~ Dirichlet(alpha 1_n)`` independently per (s, a) and ``R[s, a] ~ U[0, 1]``."""
    P = rng.dirichlet(np.full(n, alpha), size=(n, m))
    R = rng.uniform(0.0, 1.0, size=(n, m))
    return FiniteMDP(P, R, "dense")


def sparse_mdp(n, m, rng, c1=0.1, alpha=0.5):
    """Sparse family: reward 0 everywhere except one goal pair (s_g, a_g) picked at random.

    At the goal pair the success reward 1 arrives with probability ``c1`` per attempt, so ``R[s_g, a_g] = c1`` is the
    expected reward and every state satisfies Assumption A.1: ``E_{a~pi} r(s, a) = pi(a_g|s_g) c1 [s = s_g] <= C_1``
    for any policy; hence ``|r^pi_{s_i} - r^pi_{s_j}| <= C_1 <= 2 C_1 <= mu_c`` (Eq. 14). Transitions are
    ``Dirichlet(alpha 1_n)`` with a smaller concentration than the dense family (closer to deterministic).
    """
    P = rng.dirichlet(np.full(n, alpha), size=(n, m))
    R = np.zeros((n, m))
    R[rng.integers(n), rng.integers(m)] = c1
    return FiniteMDP(P, R, "sparse")


def random_mdp(n, m, rng, family="dense", **kwargs):
    """A random MDP of the ``"dense"`` (:func:`dense_mdp`) or ``"sparse"`` (:func:`sparse_mdp`) family."""
    if family == "dense":
        return dense_mdp(n, m, rng, **kwargs)
    if family == "sparse":
        return sparse_mdp(n, m, rng, **kwargs)
    raise ValueError(f"unknown MDP family {family!r}; expected 'dense' or 'sparse'")


def random_policy(n, m, rng, alpha=1.0):
    """A random stochastic policy ``pi[s, a] = pi(a|s)``, each row ``~ Dirichlet(alpha 1_m)``."""
    return rng.dirichlet(np.full(m, alpha), size=n)


def induced(mdp, pi):
    """The Markov chain of ``mdp`` under ``pi``:

    ``P^pi[s, s'] = sum_a pi(a|s) P(s'|s, a)`` and ``r^pi[s] = sum_a pi(a|s) R[s, a]`` (= ``E_{a~pi} r^a_s``).
    """
    pi = np.asarray(pi, dtype=float)
    return np.einsum("sa,sat->st", pi, mdp.P), np.einsum("sa,sa->s", pi, mdp.R)


def value(P_pi, r_pi, gamma):
    """``V^pi`` solving the Bellman equation ``V = r^pi + gamma P^pi V``, i.e. ``(I - gamma P^pi) V = r^pi``."""
    P_pi = np.asarray(P_pi, dtype=float)
    return np.linalg.solve(np.eye(len(P_pi)) - gamma * P_pi, np.asarray(r_pi, dtype=float))


def reward_gap(r_pi):
    """``|r^pi_{s_i} - r^pi_{s_j}|`` for all pairs: the reward term of the pi-bisimulation operator."""
    r_pi = np.asarray(r_pi, dtype=float)
    return np.abs(r_pi[:, None] - r_pi[None, :])


def random_metric(n, rng):
    """A random metric on n points: shortest-path distances of a complete graph with edge weights ``U[0.1, 1]``.

    Shortest paths give zero diagonal, symmetry and the triangle inequality; every pair is at distance >= 0.1.
    """
    w = rng.uniform(0.1, 1.0, size=(n, n))
    d = np.triu(w, 1)
    d = d + d.T
    for k in range(n):  # Floyd-Warshall
        d = np.minimum(d, d[:, k:k + 1] + d[k:k + 1, :])
    return d


# ------------------------------------------------------------------------------------------------ Wasserstein-1

def _marginal_matrix(n):
    """Equality constraints of the couplings C of (p, q) on n states, C flattened row-major: the n row sums
    ``sum_l C[k, l] = p[k]`` and the first n - 1 column sums ``sum_k C[k, l] = q[l]`` (the last one is implied)."""
    A = np.zeros((2 * n - 1, n * n))
    for k in range(n):
        A[k, k * n:(k + 1) * n] = 1.0
    for l in range(n - 1):
        A[n + l, l::n] = 1.0
    return A


def _check_distributions(p, q, n):
    for name, x in (("p", p), ("q", q)):
        if x.shape != (n,) or np.any(x < -1e-12) or abs(x.sum() - 1.0) > 1e-9:
            raise ValueError(f"{name} must be a probability vector on the {n} states of the cost matrix")


def w1(p, q, d, return_coupling=False):
    """Exact Wasserstein-1 distance under the ground cost ``d``, as a linear program over couplings:

    ``W_1(d)(p, q) = min_{C >= 0, C 1 = p, C^T 1 = q} sum_{k,l} C[k, l] d[k, l]``

    solved with ``scipy.optimize.linprog(method="highs")``. ``d`` is any nonnegative (n, n) cost (for a metric ``d``
    this is the Kantorovich distance). Returns the value, and the optimal coupling with ``return_coupling=True``.
    """
    p, q, d = (np.asarray(x, dtype=float) for x in (p, q, d))
    n = d.shape[0]
    if d.shape != (n, n):
        raise ValueError("the ground cost d must be a square matrix")
    _check_distributions(p, q, n)
    res = linprog(d.ravel(), A_eq=_marginal_matrix(n), b_eq=np.r_[p, q[:-1]], bounds=(0, None), method="highs",
                  options=HIGHS)
    if res.status != 0:
        raise RuntimeError(f"the W1 linear program failed: {res.message}")
    coupling = res.x.reshape(n, n)
    cost = float(coupling.ravel() @ d.ravel())
    return (cost, coupling) if return_coupling else cost


def w1_brute_force(p, q, d, max_support=3):
    """W_1(d)(p, q) by enumerating every vertex of the transportation polytope (tests only; tiny supports).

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


class Chain:
    """A finite Markov chain ``P^pi`` (an MDP under a fixed policy) with its reward ``r^pi``.

    Holds the block-diagonal LPs that compute ``W_1(d)(P^pi_{s_i}, P^pi_{s_j})`` for all pairs at once, so that the
    constraint matrices are built once per chain and reused by every operator application.
    """

    def __init__(self, P_pi, r_pi=None):
        self.P = np.asarray(P_pi, dtype=float)
        self.n = n = self.P.shape[0]
        if self.P.shape != (n, n) or np.abs(self.P.sum(1) - 1).max() > 1e-9 or self.P.min() < 0:
            raise ValueError("P^pi must be a square row-stochastic matrix")
        self.r = None if r_pi is None else np.asarray(r_pi, dtype=float)
        self._lps = {}

    @classmethod
    def from_mdp(cls, mdp, pi):
        return cls(*induced(mdp, pi))

    def _lp(self, symmetric):
        if symmetric not in self._lps:
            n = self.n
            pairs = [(i, j) for i in range(n) for j in range(i if symmetric else 0, n)]
            block = sparse.csr_matrix(_marginal_matrix(n))
            A = sparse.block_diag([block] * len(pairs), format="csc")
            b = np.concatenate([np.r_[self.P[i], self.P[j][:-1]] for i, j in pairs])
            self._lps[symmetric] = (np.array(pairs), A, b)
        return self._lps[symmetric]

    def w1_matrix(self, d, return_couplings=False):
        """``W[i, j] = W_1(d)(P^pi_{s_i}, P^pi_{s_j})`` for every pair, by one LP over all couplings at once.

        For a symmetric ``d``, ``W`` is symmetric (``W_1(d)(p, q) = W_1(d^T)(q, p)``), so only the pairs i <= j are
        solved and mirrored; otherwise all n^2 ordered pairs. With ``return_couplings=True`` also returns the
        optimal couplings ``C[i, j]`` (an (n, n, n, n) array; for a symmetric d, ``C[j, i] = C[i, j]^T``).
        """
        d = np.asarray(d, dtype=float)
        n = self.n
        if d.shape != (n, n) or not np.all(np.isfinite(d)):
            raise ValueError(f"the ground cost must be a finite ({n}, {n}) matrix")
        symmetric = bool(np.array_equal(d, d.T))
        pairs, A, b = self._lp(symmetric)
        res = linprog(np.tile(d.ravel(), len(pairs)), A_eq=A, b_eq=b, bounds=(0, None), method="highs",
                      options=HIGHS)
        if res.status != 0:
            raise RuntimeError(f"the W1 linear program failed: {res.message}")
        X = res.x.reshape(len(pairs), n, n)
        values = X.reshape(len(pairs), -1) @ d.ravel()
        W = np.empty((n, n))
        W[pairs[:, 0], pairs[:, 1]] = values
        if symmetric:
            W[pairs[:, 1], pairs[:, 0]] = values
        if not return_couplings:
            return W
        C = np.empty((n, n, n, n))
        C[pairs[:, 0], pairs[:, 1]] = X
        if symmetric:
            C[pairs[:, 1], pairs[:, 0]] = X.transpose(0, 2, 1)
        return W, C


def _as_chain(P_pi):
    return P_pi if isinstance(P_pi, Chain) else Chain(P_pi)


# ------------------------------------------------------------------------------------- operators and fixed points

def weak_operator(d, P_pi, eps, gamma):
    """The weak bisimulation operator (Def. 4.2, Eqs. 13/16):

    ``F_W^pi(d)(s_i, s_j) = eps(s_i, s_j) + gamma * W_1(d)(P^pi_{s_i}, P^pi_{s_j})``

    with the margin ``eps`` an (n, n) symmetric nonnegative matrix (the expectation of the paper's Gaussian
    ``eps ~ N(mu_c, Sigma_theta)``, per pair). ``P_pi`` is a (n, n) array or a :class:`Chain`.
    """
    return np.asarray(eps, dtype=float) + gamma * _as_chain(P_pi).w1_matrix(d)


def bisim_operator(d, P_pi, r_pi, gamma):
    """The pi-bisimulation operator (Castro, 2020):

    ``F_B^pi(d)(s_i, s_j) = |r^pi_{s_i} - r^pi_{s_j}| + gamma * W_1(d)(P^pi_{s_i}, P^pi_{s_j})``

    i.e. :func:`weak_operator` with the margin ``eps = |r^pi_{s_i} - r^pi_{s_j}|``.
    """
    return weak_operator(d, P_pi, reward_gap(r_pi), gamma)


@dataclass
class FixedPoint:
    """A fixed point ``d`` with ``residual = ||F(d) - d||_inf``; ``||d - d*||_inf <= residual / (1 - gamma)``."""

    d: np.ndarray
    iterations: int
    residual: float
    method: str


def _check_margin(eps, n):
    eps = np.asarray(eps, dtype=float)
    if eps.shape != (n, n) or not np.all(np.isfinite(eps)) or eps.min() < 0 or not np.array_equal(eps, eps.T):
        raise ValueError(f"the margin must be a finite, symmetric, nonnegative ({n}, {n}) matrix")
    return eps


def fixed_point(P_pi, eps, gamma, tol=1e-9, method="howard", max_iter=None):
    """The unique fixed point ``d* = F(d*)`` of ``F(d) = eps + gamma * W_1(d)(P^pi_{s_i}, P^pi_{s_j})``, from d = 0.

    ``F`` is a gamma-contraction in the sup norm (Lemma 4.3), so both methods converge to the same ``d*``:

    * ``"iterate"``: Banach iteration ``d_{k+1} = F(d_k)``, ``d_0 = 0``, stopped when
      ``||d_{k+1} - d_k||_inf <= tol (1 - gamma) / gamma``, which bounds ``||d_{k+1} - d*||_inf <= tol``.
      About ``log(tol) / log(gamma)`` LPs (~200 at gamma = 0.9).
    * ``"howard"`` (default): the same iteration accelerated by policy evaluation. ``F`` is the Bellman
      optimality operator of a min-cost MDP on pairs whose actions are couplings,
      ``F(d)(i, j) = eps(i, j) + gamma min_{C in Pi(P_i, P_j)} <C, d>``; so after computing ``F(d_k)`` and its optimal
      couplings ``C_k`` by LP, set ``d_{k+1}`` to the solution of the linear system ``d = eps + gamma <C_k, d>``
      (Howard's policy iteration). It stops on the same criterion, ``||F(d_k) - d_k||_inf <= tol (1 - gamma) / gamma``,
      returning ``F(d_k)``, and takes a handful of LPs. Needs a symmetric margin (the fixed point is then symmetric).

    Returns a :class:`FixedPoint`.
    """
    if not 0.0 < gamma < 1.0:
        raise ValueError("gamma must be in (0, 1)")
    chain = _as_chain(P_pi)
    n = chain.n
    eps = _check_margin(eps, n)
    stop = tol * (1.0 - gamma) / gamma
    d = np.zeros((n, n))
    if method == "iterate":
        if max_iter is None:  # ||d_k - d_{k-1}||_inf <= gamma^(k-1) max(eps), so this many steps always suffice
            top = float(eps.max())
            max_iter = 1 if top == 0 else 10 + int(math.ceil(max(0.0, math.log(stop / top) / math.log(gamma))))
        for k in range(1, max_iter + 1):
            new = eps + gamma * chain.w1_matrix(d)
            change = float(np.abs(new - d).max())
            d = new
            if change <= stop:
                return FixedPoint(d, k, change, method)
        raise RuntimeError(f"fixed-point iteration did not converge in {max_iter} steps")
    if method != "howard":
        raise ValueError(f"unknown method {method!r}; expected 'howard' or 'iterate'")
    pairs = np.array([(i, j) for i in range(n) for j in range(i, n)])
    index = np.empty((n, n), dtype=int)
    index[pairs[:, 0], pairs[:, 1]] = np.arange(len(pairs))
    index[pairs[:, 1], pairs[:, 0]] = np.arange(len(pairs))
    to_pair = np.zeros((n * n, len(pairs)))
    to_pair[np.arange(n * n), index.ravel()] = 1.0  # the ordered pair (k, l) -> its unordered pair
    for k in range(1, (max_iter or 100) + 1):
        W, C = chain.w1_matrix(d, return_couplings=True)
        new = eps + gamma * W
        change = float(np.abs(new - d).max())
        if change <= stop:
            return FixedPoint(new, k, change, method)
        M = C[pairs[:, 0], pairs[:, 1]].reshape(len(pairs), n * n) @ to_pair
        x = np.linalg.solve(np.eye(len(pairs)) - gamma * M, eps[pairs[:, 0], pairs[:, 1]])
        d = x[index]
    raise RuntimeError(f"policy iteration did not converge in {k} steps (last change {change:.3g})")


def pi_bisim_metric(P_pi, r_pi, gamma, **kwargs):
    """``d_B^pi``: the fixed point of :func:`bisim_operator`,
    ``d = |r^pi_i - r^pi_j| + gamma W_1(d)(P^pi_i, P^pi_j)``."""
    return fixed_point(P_pi, reward_gap(r_pi), gamma, **kwargs).d


def weak_bisim_metric(P_pi, eps, gamma, **kwargs):
    """``d_W^pi``: the fixed point of :func:`weak_operator`, ``d = eps(i, j) + gamma W_1(d)(P^pi_i, P^pi_j)``."""
    return fixed_point(P_pi, eps, gamma, **kwargs).d


def contraction_ratio(d1, d2, P_pi, eps, gamma):
    """``||F_W(d1) - F_W(d2)||_inf / ||d1 - d2||_inf``, which Lemma 4.3 bounds by gamma."""
    chain = _as_chain(P_pi)
    return float(np.abs(weak_operator(d1, chain, eps, gamma) - weak_operator(d2, chain, eps, gamma)).max()
                 / np.abs(np.asarray(d1) - np.asarray(d2)).max())


# ----------------------------------------------------------------------------------------------------- margins

def slack_margin(r_pi, rng, scale=None, zero_fraction=0.5):
    """A margin satisfying the theorems' condition pair by pair: ``eps(i, j) = |r^pi_i - r^pi_j| + slack(i, j)``.

    ``slack`` is symmetric with zero diagonal, ``U[0, scale]`` on each pair i < j (``scale`` defaults to the
    largest reward gap) and exactly 0 on a random ``zero_fraction`` of the pairs, where ``eps`` meets the condition
    with equality.
    """
    gap = reward_gap(r_pi)
    n = len(gap)
    scale = scale if scale is not None else (gap.max() or 1.0)
    slack = rng.uniform(0.0, scale, size=(n, n)) * (rng.uniform(size=(n, n)) >= zero_fraction)
    slack = np.triu(slack, 1)
    return gap + slack + slack.T


def constant_margin(n, mu_c):
    """The paper's margin in expectation: ``eps(s_i, s_j) = mu_c`` for every pair, the diagonal included.

    Its weak metric is the constant ``mu_c / (1 - gamma)``: a constant d gives ``W_1(d) = d`` for any pair of
    distributions, so ``F_W(c 1) = (mu_c + gamma c) 1``, whose fixed point is ``c = mu_c / (1 - gamma)``.
    """
    return np.full((n, n), float(mu_c))


# ------------------------------------------------------------------------------------------------------ the check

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
            chain = Chain.from_mdp(mdp, random_policy(n_states, n_actions, rng))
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
