description: >-
  Figure 12: SRL inside Kemertas et al.'s framework (the SAC backbone) against their method with and without the
  norm constraint, on the sparse Gym tasks with Nm = 1, 2, 3 distractor multiples, 10 seeds, the presets' budgets
  (50k / 100k steps). States and small networks: CPU runs.
axes:
  task: [gym/continuous_cartpole, gym/sparse_pendulum]
  noise_dims: [1, 2, 3]
  method:
    srl: [agent=srl]
    kemertas: [agent=kemertas]
    kemertas_nonorm: [agent=kemertas, kemertas.max_norm=false]
  seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
overrides: [backbone=sac]
resources: {cpus: 1, gpus: 0, memory_gb: 2}
