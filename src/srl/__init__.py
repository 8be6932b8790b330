"""srl: representation learning for sparse-reward RL from pixels, on the DrQ-v2 backbone.

``srl.train(agent=..., task=..., seed=..., **keys)`` and ``srl.load(run_dir)`` are the Python API (srl/api.py).
"""

__version__ = "0.1.0"

from srl.envs.registration import register_all as _register_envs  # noqa: E402  (gymnasium ids: srl/<suite>-<task>-v0)
from srl import train  # noqa: E402,F401  (the package srl/train, callable: srl.api.train)
from srl.api import load  # noqa: E402,F401

_register_envs()
