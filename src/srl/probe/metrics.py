"""Probes of a batch of latents against ground truth, each a number with a known answer on synthetic data.

    task information   cross-validated R^2 of the true state from the latent (ridge, scikit-learn)
    leakage            the same R^2 for the distractor dimensions: 0 means the latent dropped them
    effective rank     exp(entropy of the normalised singular values) of the centred latents (Roy and
                       Vetterli 2007): k for k equally used directions, 1 for a collapse onto a line
    spread             mean pairwise distance over mean norm: 0 when every state maps to one point
    saturation         fraction of units with |z| > 0.99, for latents that end in a tanh
    alignment          Spearman correlation between latent distances and true-state distances, and
                       between latent distances and value gaps |V(s_i) - V(s_j)|, over sampled pairs
"""

import numpy as np
from scipy.stats import spearmanr

SATURATED = 0.99
ALPHAS = np.logspace(-3, 3, 13)  # ridge penalties RidgeCV chooses from (standardised features)


def ridge_r2(latents, targets, folds=5, seed=0):
    """Cross-validated R^2 of ``targets`` (N, K) from ``latents`` (N, D): each fold's ridge (its penalty chosen by
    RidgeCV's leave-one-out on the training part, features standardised) predicts the held-out part; R^2 of the
    pooled predictions, averaged over the target columns that vary. NaN when none varies."""
    from sklearn.linear_model import RidgeCV
    from sklearn.model_selection import KFold, cross_val_predict
    from sklearn.metrics import r2_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    targets = np.asarray(targets, dtype=np.float64).reshape(len(targets), -1)
    varying = targets.std(0) > 1e-8 * (1 + np.abs(targets).max(0))
    if not varying.any():
        return float("nan")
    targets = targets[:, varying]
    model = make_pipeline(StandardScaler(), RidgeCV(alphas=ALPHAS))
    predicted = cross_val_predict(model, np.asarray(latents, dtype=np.float64), targets,
                                  cv=KFold(folds, shuffle=True, random_state=seed))
    return float(r2_score(targets, predicted, multioutput="uniform_average"))


def effective_rank(latents):
    """exp(H(p)), p = the singular values of the centred latents over their sum."""
    centred = np.asarray(latents, dtype=np.float64) - np.mean(latents, axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    if singular.sum() <= 0:
        return 1.0
    p = singular / singular.sum()
    p = p[p > 0]
    return float(np.exp(-(p * np.log(p)).sum()))


def sample_pairs(n, count, seed=0):
    """``count`` pairs (i, j), i != j, drawn uniformly with a seeded generator."""
    rng = np.random.default_rng(seed)
    i = rng.integers(0, n, count)
    j = (i + rng.integers(1, n, count)) % n
    return i, j


def spread(latents, pairs):
    i, j = pairs
    distances = np.linalg.norm(latents[i] - latents[j], axis=-1)
    return float(distances.mean() / max(np.linalg.norm(latents, axis=-1).mean(), 1e-12))


def saturation(latents):
    return float((np.abs(latents) > SATURATED).mean())


def alignment(latents, reference, pairs):
    """Spearman correlation of ||z_i - z_j|| with ``reference`` distances: a (N, K) array (Euclidean distance of
    its standardised columns) or a (N,) vector (absolute gaps, as for values). NaN if either side is constant."""
    i, j = pairs
    latent_distance = np.linalg.norm(latents[i] - latents[j], axis=-1)
    reference = np.asarray(reference, dtype=np.float64)
    if reference.ndim == 1:
        reference_distance = np.abs(reference[i] - reference[j])
    else:
        scale = reference.std(0)
        reference = reference[:, scale > 0] / scale[scale > 0]
        reference_distance = np.linalg.norm(reference[i] - reference[j], axis=-1)
    if np.ptp(latent_distance) == 0 or np.ptp(reference_distance) == 0:
        return float("nan")
    return float(spearmanr(latent_distance, reference_distance).statistic)
