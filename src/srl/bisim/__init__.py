"""Bisimulation metrics: exact finite-MDP computations (``srl.bisim.finite``) used to check the paper's theory."""
