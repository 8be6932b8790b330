from srl.data.augment import random_shift
from srl.data.replay import Batch, ReplayBuffer

__all__ = ["Batch", "ReplayBuffer", "random_shift"]
