"""The Python API, for a notebook or a script of one's own (docs/training.md#python):

    import srl
    run = srl.train(agent="srl", task="dmc/cartpole_swingup", seed=3, obs="states", num_train_frames=20000)
    run.path, run.evals[-1]["episode_reward"], run.table()      # the run directory, eval.csv's rows, a DataFrame
    policy = srl.load(run.path)
    action = policy.act(obs)                                    # the mean action, as the evaluations take it

``srl.train`` runs exactly what ``srl train agent=... task=... seed=... key=value ...`` runs (the same config,
run directory, resumption and logs) and raises the command line's one-sentence :class:`~srl.errors.UserError`
for bad input. Keys with a dot go in as a mapping (``srl={"T": 3}``) or a dict splat (``**{"srl.T": 3}``).
"""

from __future__ import annotations

import contextlib
import os
import random
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from omegaconf import DictConfig

from srl.errors import UserError
from srl.policy import Policy

if TYPE_CHECKING:  # an optional dependency (the stats extra), for Run.table's hint alone
    import pandas

__all__ = ["Policy", "Run", "load", "overrides_of", "train"]


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    return str(value)


def overrides_of(agent: str | None = None, task: str | None = None, seed: int | None = None,
                 **keys: Any) -> list[str]:
    """The ``key=value`` list ``srl train`` would get: nested mappings flattened to dotted keys."""
    out = [f"{name}={_value(value)}" for name, value in (("agent", agent), ("task", task), ("seed", seed))
           if value is not None]

    def add(prefix, value):
        if isinstance(value, dict):
            for key, inner in value.items():
                add(f"{prefix}.{key}", inner)
        else:
            out.append(f"{prefix}={_value(value)}")

    for name, value in keys.items():
        add(name, value)
    return out


@dataclass
class Run:
    """A run directory after :func:`train`: its absolute ``path``, resolved ``config`` and ``evals``, eval.csv's
    rows as floats (``frame``, ``episode_reward``, ... one row per evaluation)."""

    path: Path
    config: DictConfig
    evals: list[dict[str, float]] = field(default_factory=list)

    def table(self) -> pandas.DataFrame:
        """eval.csv as a pandas DataFrame (pandas comes with the stats extra)."""
        try:
            import pandas
        except ImportError:
            raise UserError('Run.table() needs pandas: pip install -e ".[stats]", or read run.evals') from None
        return pandas.DataFrame(self.evals)


@contextlib.contextmanager
def _callers_generators() -> Iterator[None]:
    """Put back the global generators (random, numpy, torch's CPU one and CUDA's where the caller had started it)
    that a run seeds from its config, so that a notebook's own draws go on as they would have."""
    import torch

    python, legacy = random.getstate(), np.random.get_state()
    cuda = torch.cuda.is_initialized()
    with torch.random.fork_rng(devices=list(range(torch.cuda.device_count())) if cuda else []):
        try:
            yield
        finally:
            random.setstate(python)
            np.random.set_state(legacy)


def train(agent: str | None = None, task: str | None = None, seed: int | None = None, quiet: bool = True,
          **keys: Any) -> Run:
    """Train one run, or resume it from its checkpoint, exactly as ``srl train`` does, and return it.

    Args:
        agent: the method: ``drqv2`` (the default), ``srl``, ``dbc``, ``kemertas``, ``drm``, ... (``srl keys``).
        task: ``<suite>/<name>``, e.g. ``dmc/cartpole_swingup_sparse`` or ``gym/continuous_cartpole`` (the default
            is ``dmc/walker_walk``).
        seed: the run's seed (its directory is ``seed<k>``; the default is 1).
        quiet: False draws the progress bar (a notebook's widget in a notebook, through ``tqdm.auto``).
        **keys: any config key (docs/config-keys.md), ``num_train_frames=20000``; a dotted key as a mapping
            (``srl={"T": 3}``) or a splat (``**{"srl.T": 3}``).

    Returns:
        The :class:`Run`: ``path``, the run directory as an absolute path; ``config``, the resolved configuration;
        ``evals``, eval.csv's rows; ``table()``, those rows as a pandas DataFrame. A run already finished is
        returned without training.

    Raises:
        srl.errors.UserError: (a ValueError) for bad input, with the command line's one sentence.

    The global ``random``, ``numpy`` and ``torch`` generators, which the run seeds, are as the caller left them
    when it returns. Torch's thread count is the caller's: on a small machine ``torch.set_num_threads`` to the
    number of cores (docs/training.md#python).
    """
    from srl.analysis.runs import read_evals
    from srl.config import load_config
    from srl.training.trainer import Trainer

    cfg = load_config(overrides_of(agent, task, seed, **keys))
    with _callers_generators():
        path = Path(os.path.abspath(Trainer(cfg, quiet=quiet).run()))
    return Run(path, cfg, read_evals(path / "eval.csv"))


def load(run_dir: str | os.PathLike, weights: str | os.PathLike | None = None) -> Policy:
    """The policy of a finished run: its agent from ``checkpoint.pt``, or from ``weights`` (a file of the run's
    ``weights/``, as ``keep_weights_every_frames`` kept them: ``"weights/frame_000004000.pt"``, read inside the run
    directory first, else as a path from here), on the CPU. See :class:`srl.policy.Policy` for the
    observations it takes."""
    from srl.analysis.trained import load_trained

    with _callers_generators():  # building the networks seeds torch's generator
        trained = load_trained(run_dir, weights, env=True)
    try:
        space = trained.env.observation_space
        frame_shape = tuple(int(n) for n in space.shape)
    finally:
        trained.close()
    from srl.envs import proprio_dim

    return Policy(Path(os.path.abspath(run_dir)), trained.cfg, trained.agent, frame_shape, trained.cfg.frame_stack,
                  proprio_dim(trained.cfg), trained.frame)
