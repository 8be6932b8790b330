"""Bisimulation metrics: batch math for the objectives (``srl.bisim.metric``) and exact finite-MDP
computations used to check the paper's theory (``srl.bisim.finite``)."""
