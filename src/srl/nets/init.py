import torch.nn as nn


def weight_init(module):
    """DrQ-v2's init: orthogonal weights (ReLU gain for convs), zero biases; LayerNorm keeps its defaults."""
    if isinstance(module, nn.Linear):
        nn.init.orthogonal_(module.weight.data)
        if module.bias is not None:
            module.bias.data.fill_(0.0)
    elif isinstance(module, nn.Conv2d):
        nn.init.orthogonal_(module.weight.data, nn.init.calculate_gain("relu"))
        if module.bias is not None:
            module.bias.data.fill_(0.0)
