"""Experiment grids: a YAML file names its axes, the overrides every run shares, and what one run needs.

    description: Figure 12 ...
    axes:                                  # the runs are the product of the axes, in file order
      task: [gym/continuous_cartpole, gym/sparse_pendulum]   # a list: the values of one config key
      noise_dims: [1, 2, 3]
      method:                              # a mapping: named bundles of overrides
        srl: [agent=srl]
        kemertas_nonorm: [agent=kemertas, kemertas.max_norm=false]
      seed: [1, 2, 3]
    overrides: [backbone=sac]              # every run
    resources: {cpus: 1, gpus: 0, memory_gb: 4}   # per run, what Ray reserves

``srl sweep experiment=<grid> --only seed=2 --only setting=pendulum,cartpole`` runs a slice of the grid: each
``--only`` keeps the named entries of one axis (a list axis by value, a mapping axis by label). A slice's runs
have the directories they have in the whole grid, so a grid run slice by slice (a session at a time, one machine
each) ends the same as one run whole.

Run directories: ``<runs_dir>/<grid>/<task>/<agent>/seed<k>`` when the only axes are task, agent and seed (the
grid is the experiment); otherwise ``<runs_dir>/<grid>/<variant>/<task>/<agent>/seed<k>``, where the variant joins
the labels of the other axes (``noise_dims1_kemertas_nonorm``). Two runs never share a directory, and
``srl table runs/<grid>`` has a row per variant and agent.
"""

import copy
import functools
import itertools
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from omegaconf import OmegaConf

from srl.config import _is_config_key, load_shared_config
from srl.errors import UserError

OWN_FOLDERS = ("task", "agent", "seed")  # axes the run directory already spells out
GROUPS = ("task", "agent", "backbone", "variant")


@dataclass
class Resources:
    cpus: float = 1.0
    gpus: float = 0.0
    memory_gb: float = 0.0  # 0: no reservation


@dataclass
class Run:
    overrides: list  # what `srl train` gets
    variant: str
    composed: object = None  # the configuration, shared by the seeds of one setting (read-only)
    seed: int | None = None  # this run's seed where it differs from ``composed``'s

    @functools.cached_property
    def cfg(self):
        """The run's own configuration, copied from the shared one on first use: a grid of hundreds of runs
        loads in the time of its settings, not of its runs."""
        if self.seed is None or self.seed == self.composed.seed:
            return self.composed
        cfg = copy.deepcopy(self.composed)
        OmegaConf.set_readonly(cfg, False)
        cfg.seed = self.seed
        OmegaConf.set_readonly(cfg, True)
        return cfg

    @property
    def run_dir(self):
        from srl.training.rundir import run_directory

        shared = run_directory(self.composed)  # the seed's folder named from the seed, not from a copy
        return shared if self.seed is None else shared.with_name(f"seed{self.seed}")


@dataclass
class Grid:
    name: str
    path: Path
    description: str
    axes: dict  # name -> [(label, [overrides])]
    overrides: list
    resources: Resources
    runs: list = field(default_factory=list)


def shipped_grids():
    """The grids that come with srl (package data: ``srl/experiments/*.yaml``), found from a checkout or a wheel."""
    return Path(str(resources.files("srl") / "experiments"))


def find_grid(name):
    """A grid file: a path, ``experiments/<name>.yaml`` of the working directory (a user's own), or one of srl's."""
    candidates = [Path(name), Path("experiments") / f"{name}.yaml", shipped_grids() / f"{name}.yaml"]
    for path in candidates:
        if path.is_file():
            return path
    known = sorted(p.stem for p in shipped_grids().glob("*.yaml"))
    raise UserError(f"no experiment grid {name!r}: pass a YAML file or one of {', '.join(known) or 'none found'}")


def _label(key, value):
    text = f"{key.split('.')[-1]}{value}"
    return re.sub(r"[^A-Za-z0-9_.+-]", "-", text)


def _axis(name, values, where):
    """[(label, [overrides])] of one axis."""
    if isinstance(values, dict) or OmegaConf.is_dict(values):
        bundles = []
        for label, overrides in values.items():
            if isinstance(overrides, str):
                overrides = [overrides]
            if not all(isinstance(o, str) and "=" in o for o in overrides):
                raise UserError(f"{where}: axis {name!r}, entry {label!r} must be a list of key=value overrides")
            bundles.append((str(label), list(overrides)))
        return bundles
    if not isinstance(values, list) and not OmegaConf.is_list(values):
        raise UserError(f"{where}: axis {name!r} must be a list of values or a mapping of named override lists")
    if name not in GROUPS and not _is_config_key(name):
        raise UserError(f"{where}: axis {name!r} is not a config key (the README lists them under 'Config keys'); "
                        "name a key, or make the axis a mapping of named override lists")
    if not values:
        raise UserError(f"{where}: axis {name!r} has no values")
    return [(_label(name, v), [f"{name}={v}"]) for v in values]


def _entry_name(overrides, label, mapping):
    """What ``--only`` calls an axis entry: a mapping axis's label, a list axis's value."""
    return label if mapping else overrides[0].partition("=")[2]


def parse_only(texts):
    """``["seed=2,3", "agent=srl"]`` -> ``{"seed": {"2", "3"}, "agent": {"srl"}}``."""
    only = {}
    for text in texts:
        axis, sep, names = text.partition("=")
        if not sep or not axis or not names:
            raise UserError(f"--only {text!r} is not AXIS=VALUE[,VALUE...], e.g. --only seed=2 --only agent=srl,dbc")
        only.setdefault(axis, set()).update(n for n in names.split(",") if n)
    return only


def _slice(axes, raw_axes, only, where):
    """The axes narrowed to the entries ``only`` names; one sentence for an axis or entry the grid lacks."""
    for axis, names in only.items():
        if axis not in axes:
            raise UserError(f"--only {axis}=...: {where} has no axis {axis!r}; its axes are {', '.join(axes)}")
        mapping = isinstance(raw_axes[axis], dict)
        known = [_entry_name(bundle, label, mapping) for label, bundle in axes[axis]]
        missing = sorted(names - set(known))
        if missing:
            raise UserError(f"--only {axis}={missing[0]}: axis {axis!r} of {where} has no entry {missing[0]!r}; "
                            f"its entries are {', '.join(known)}")
        axes[axis] = [(label, bundle) for (label, bundle), name in zip(axes[axis], known) if name in names]
    return axes


def load_grid(name, runs_dir="runs", extra=(), only=None):
    """The grid and its runs (those ``only`` keeps: axis -> entry names), each configuration composed and checked
    before anything starts."""
    path = find_grid(name)
    try:
        raw = OmegaConf.to_container(OmegaConf.load(path))
    except Exception as error:  # a YAML syntax error
        raise UserError(f"{path} is not a readable grid ({type(error).__name__}): fix its YAML") from None
    where = str(path)
    unknown = set(raw or {}) - {"description", "axes", "overrides", "resources"}
    if unknown:
        raise UserError(f"{where}: unknown section {sorted(unknown)[0]!r}: a grid has description, axes, "
                        "overrides and resources")
    if not raw or not raw.get("axes"):
        raise UserError(f"{where}: a grid needs an 'axes' section")
    axes = {axis: _axis(axis, values, where) for axis, values in raw["axes"].items()}
    axes = _slice(axes, raw["axes"], only or {}, where)
    try:
        resources = Resources(**(raw.get("resources") or {}))
    except TypeError:
        raise UserError(f"{where}: resources take cpus, gpus and memory_gb") from None
    grid = Grid(path.stem, path, raw.get("description", ""), axes, list(raw.get("overrides") or []), resources)
    variants = any(axis not in OWN_FOLDERS for axis in axes)
    base = [*grid.overrides, f"runs_dir={Path(runs_dir) / grid.name if variants else Path(runs_dir)}", *extra]
    composed = {}
    for combination in itertools.product(*axes.values()):
        labels = [label for axis, (label, _) in zip(axes, combination) if axis not in OWN_FOLDERS]
        variant = "_".join(labels) if variants else grid.name
        overrides = [*base, *(o for _, bundle in combination for o in bundle), f"experiment={variant}"]
        seeds = [o for o in overrides if o.startswith("seed=")]
        plain = seeds and seeds[-1].partition("=")[2].isdigit()
        key = tuple(o for o in overrides if not (plain and o.startswith("seed="))) if plain else tuple(overrides)
        if key not in composed:  # the seeds of one setting share its composition (Hydra takes ~50 ms a run)
            try:
                composed[key] = load_shared_config(overrides)
            except UserError as error:
                raise UserError(f"{where}: the run {' '.join(overrides)} does not compose: {error}") from None
        grid.runs.append(Run(overrides, variant, composed[key], int(seeds[-1].partition("=")[2]) if plain else None))
    directories = [run.run_dir for run in grid.runs]
    if len(set(directories)) != len(directories):
        twice = next(d for d in directories if directories.count(d) > 1)
        raise UserError(f"{where}: two runs would share {twice}: give the axes that tell them apart a label "
                        "(a mapping axis) or drop the duplicate")
    return grid
