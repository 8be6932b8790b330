"""Exact Wasserstein-1 distances between distributions on finite state sets, as linear programs over couplings
solved by HiGHS: one pair (:func:`w1`), or every pair of a Markov chain's rows at once (:class:`Chain`)."""

import numpy as np
import scipy.sparse as sparse
from scipy.optimize import linprog

# Dual simplex without presolve: faster on these small, structured transportation LPs; tight tolerances so that
# W_1 is exact to ~1e-10 (the defaults are 1e-7).
HIGHS = {"presolve": False, "primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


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


def as_chain(P_pi):
    """``P_pi`` as a :class:`Chain` (an (n, n) array is wrapped)."""
    return P_pi if isinstance(P_pi, Chain) else Chain(P_pi)
