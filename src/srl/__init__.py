"""srl: representation learning for sparse-reward RL from pixels, on the DrQ-v2 backbone."""

__version__ = "0.1.0"
