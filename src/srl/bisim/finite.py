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
HiGHS, V^pi a linear solve, the metrics fixed points of the operators. W_1 is :mod:`srl.bisim.wasserstein`'s; the check on
random finite MDPs and its table (``srl theory check``) are :mod:`srl.bisim.theory`'s. Pure numpy/scipy; nothing
here touches the agents.

Shapes: ``n`` states, ``m`` actions; ``P[s, a, s']``, ``R[s, a]``, ``pi[s, a]``, ``P^pi[s, s']``, ``r^pi[s]``, and
metrics, margins and ground costs are ``(n, n)`` arrays indexed by ``(s_i, s_j)``.
"""

import math
from dataclasses import dataclass

import numpy as np

from srl.bisim.wasserstein import Chain, as_chain, w1  # noqa: F401  (Chain and w1: part of this module's API)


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


def chain_of(mdp, pi):
    """The :class:`Chain` of ``mdp`` under ``pi`` (its W_1 LPs built once, reused by every operator application);
    here, not in wasserstein.py, so that the LP module knows nothing of MDPs and the imports run one way."""
    return Chain(*induced(mdp, pi))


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


# ------------------------------------------------------------------------------------- operators and fixed points

def weak_operator(d, P_pi, eps, gamma):
    """The weak bisimulation operator (Def. 4.2, Eqs. 13/16):

    ``F_W^pi(d)(s_i, s_j) = eps(s_i, s_j) + gamma * W_1(d)(P^pi_{s_i}, P^pi_{s_j})``

    with the margin ``eps`` an (n, n) symmetric nonnegative matrix (the expectation of the paper's Gaussian
    ``eps ~ N(mu_c, Sigma_theta)``, per pair). ``P_pi`` is a (n, n) array or a :class:`Chain`.
    """
    return np.asarray(eps, dtype=float) + gamma * as_chain(P_pi).w1_matrix(d)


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
    chain = as_chain(P_pi)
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
    chain = as_chain(P_pi)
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
