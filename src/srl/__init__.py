"""srl: representation learning for sparse-reward RL from pixels, on the DrQ-v2 backbone."""

__version__ = "0.1.0"

from srl.envs.registration import register_all as _register_envs  # noqa: E402  (gymnasium ids: srl/<suite>-<task>-v0)

_register_envs()
