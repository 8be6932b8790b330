"""Bisimulation metrics: batch math for the objectives (``srl.bisim.metric``, ``srl.bisim.norm``), and the exact
finite-MDP computations (``wasserstein``, ``finite``) that check the paper's theory (``theory``)."""
