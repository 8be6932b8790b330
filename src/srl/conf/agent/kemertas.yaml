# @package _global_
# Kemertas & Aumentado-Armstrong (2021) on the DrQ-v2 backbone: DBC's objective with c_R / c_T weights, a
# distance choice, the norm constraint (kemertas.max_norm), the forward-model intrinsic reward
# (kemertas.ir_weight) and the inverse-dynamics regulariser (kemertas.id_weight). Keys: config.yaml and
# srl/config.py (KemertasConfig); spec/algorithms.md 5. The gym presets set their per-task weights.
agent:
  name: kemertas
