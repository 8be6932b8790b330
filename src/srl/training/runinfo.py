"""What a run directory records about where it came from: config, versions, git revision, command, and the
machine of every sitting (a run resumed on another CPU is bit-for-bit repeatable only sitting by sitting, and its
time per frame is that machine's)."""

import json
import os
import platform
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import torch

import srl
from srl.utils.precision import cpu_has_native_bf16

DISTRIBUTION = "srl-bisim"  # pyproject.toml's name: "srl" on the package index is another project
PACKAGES = (DISTRIBUTION, "torch", "numpy", "gymnasium", "mujoco", "dm_control", "metaworld", "gymnasium-robotics",
            "hydra-core", "omegaconf", "ray")


def package_versions():
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return versions


def git_revision():
    source = Path(srl.__file__).resolve().parent
    try:
        revision = subprocess.run(["git", "rev-parse", "HEAD"], cwd=source, capture_output=True, text=True,
                                  timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=source,
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    if not revision:
        return "unknown"
    return revision + ("-dirty" if dirty else "")


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            return next(line for line in f if line.startswith("model name")).split(":", 1)[1].strip()
    except (OSError, StopIteration):
        return platform.processor() or "unknown"


def machine():
    """The CPU a sitting ran on: its model, the vector ISA torch dispatches to (AVX2 and AVX-512 round fp32 sums
    differently), whether bf16 is native, and the threads torch was given."""
    return {"cpu": cpu_model(), "isa": torch.backends.cpu.get_cpu_capability(), "native_bf16": cpu_has_native_bf16(),
            "logical_cpus": os.cpu_count(), "torch_threads": torch.get_num_threads()}


def write_run_info(run_dir, extra, from_frame=None):
    """The latest sitting's record, with every sitting's start (frame, time, revision, machine) in ``sittings``.
    ``from_frame`` is the checkpoint's frame when the run resumes, None for a fresh run (which starts the list)."""
    path = Path(run_dir, "run_info.json")
    info = {"srl": srl.__version__, "distribution": DISTRIBUTION, "git_revision": git_revision(), "python": sys.version.split()[0],
            "platform": platform.platform(), "command": sys.argv, "packages": package_versions(),
            "machine": machine(), **extra}
    sittings = _earlier_sittings(path) if from_frame is not None else []
    sittings.append({"from_frame": from_frame or 0, "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                     "git_revision": info["git_revision"], "machine": info["machine"]})
    info["sittings"] = sittings
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(info, indent=2) + "\n")
    os.replace(tmp, path)
    return info


def _earlier_sittings(path):
    """The sittings an existing record lists; a record from before they were kept stands for one sitting, whose
    machine it did not record."""
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return []
    if "sittings" in old:
        return list(old["sittings"])
    return [{"from_frame": old.get("resumed_from_frame") or 0, "started": None,
             "git_revision": old.get("git_revision"), "machine": old.get("machine")}]
