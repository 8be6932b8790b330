"""Finding the runs under a directory and reading what they recorded, without executing anything they hold.

A run is a directory with the ``config.yaml`` the trainer resolved and an ``eval.csv``
(``runs/<experiment>/<task>/<agent>/seed<k>/``). Its *method* is the path from the directory asked about to the
agent folder, minus the task: ``srl`` or ``kemertas_sac`` under one experiment, ``fig12_nm1/srl_sac`` under
``runs/``. So the rows of a table say exactly which folders they summarise.
"""

import csv
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import OmegaConf

from srl.errors import UserError

# The success column each suite's tables read (README "Suites"): any-step success on MetaWorld, DrM's
# goal-held criterion on Adroit. Suites without one have no success table.
SUCCESS_COLUMN = {"metaworld": "success_rate", "adroit": "goal_held_rate"}


@dataclass
class Run:
    path: Path
    method: str
    task: str
    seed: int
    num_train_frames: int
    num_eval_episodes: int
    evals: list = field(default_factory=list)  # eval.csv rows, numbers as floats, in frame order
    config: dict = field(default_factory=dict, repr=False)  # the resolved config.yaml, as plain values

    def setting(self, dotted):
        """The value of one config key (``noise_dims``, ``srl.margin``) in this run, or a one-sentence error."""
        value = self.config
        for part in dotted.split("."):
            if not isinstance(value, dict) or part not in value:
                raise UserError(f"{self.path} has no config key {dotted!r}: name a key of its config.yaml")
            value = value[part]
        return value

    @property
    def finished(self):
        return bool(self.evals) and self.evals[-1]["frame"] >= self.num_train_frames

    def curve(self, column="episode_reward"):
        """(frames, values) of one eval.csv column; the rows that lack it are left out."""
        rows = [r for r in self.evals if column in r and not math.isnan(r[column])]
        return [r["frame"] for r in rows], [r[column] for r in rows]

    def success_column(self):
        return SUCCESS_COLUMN.get(self.task.partition("/")[0])


def read_evals(path):
    """eval.csv's rows as floats (missing values NaN), in frame order."""
    with open(path, newline="") as f:
        rows = []
        for row in csv.DictReader(f):
            rows.append({key: float(value) if value not in ("", None) else math.nan for key, value in row.items()})
    return sorted(rows, key=lambda r: r["frame"])


def _method(root, run_dir, task):
    """The agent folder's name, after the folders between ``root`` and the task folders (the experiment)."""
    above = run_dir.relative_to(root).parts[:-1][:-1]  # below root, above the agent folder and its seed folder
    task_parts = tuple(task.split("/"))
    for k in range(len(task_parts), 0, -1):  # root may sit inside the task folders
        if above[-k:] == task_parts[-k:]:
            above = above[:-k]
            break
    return "/".join((*above, run_dir.parent.name))


def find_runs(root):
    """Every run under ``root`` (or ``root`` itself), sorted by method, task and seed."""
    root = Path(root)
    if not root.is_dir():
        raise UserError(f"{root} is not a directory: pass the runs directory of an experiment, e.g. runs/table4")
    runs = []
    for eval_csv in sorted(root.rglob("eval.csv")):
        run_dir = eval_csv.parent
        config_path = run_dir / "config.yaml"
        if not config_path.is_file():
            continue
        cfg = OmegaConf.load(config_path)  # YAML only: nothing in a run directory is executed
        task = cfg.task_name
        runs.append(Run(path=run_dir, method=_method(root, run_dir, task), task=task, seed=int(cfg.seed),
                        num_train_frames=int(cfg.num_train_frames), num_eval_episodes=int(cfg.num_eval_episodes),
                        evals=read_evals(eval_csv),
                        config=OmegaConf.to_container(cfg)))
    if not runs:
        raise UserError(f"{root} holds no run (a folder with config.yaml and eval.csv): pass the directory "
                        f"that `srl train` or `srl sweep` wrote, e.g. runs/table4")
    return sorted(runs, key=lambda r: (r.method, r.task, r.seed))


def keep_files(run, root, dest, names=("config.yaml", "eval.csv")):
    """Copy the files of ``run`` that ``srl plot``, ``srl table`` and ``srl stats`` read under ``dest``, at its path
    below ``root``: the rows a slice commits keep their curves, since ``runs/`` is not kept between sessions."""
    kept = Path(dest) / run.path.relative_to(root)
    kept.mkdir(parents=True, exist_ok=True)
    for name in names:
        shutil.copyfile(run.path / name, kept / name)
    return kept
