description: >-
  Figure 12 at the paper's budget: SRL inserted into Kemertas et al.'s framework (the SAC backbone), under both
  readings (docs/experiments/fig12.md): their method's 2 x 2 (norm; their intrinsic reward + inverse dynamics),
  SRL as their update steps it (variant=srl_their_update) bare and with their IR + ID, and SRL at its own
  defaults, on the sparse Gym tasks with N_m = 1, 2, 3, 10 seeds, the presets' budgets (50k / 100k steps, batch
  512), seeds first. The cartpole panel with N_m = 1 at 3 seeds is the slice these CPUs can afford (28 to 42
  core-minutes a run): --only seed=1,2,3 --only task=gym/continuous_cartpole --only noise_dims=1
  --only method=srl_theirs,srl_theirs_ir_id,kemertas,kemertas_norm_only.
axes:
  seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  task: [gym/continuous_cartpole, gym/sparse_pendulum]
  noise_dims: [1, 2, 3]
  method:
    srl_theirs: [variant=srl_their_update]
    srl_theirs_ir_id: [variant=srl_their_update, extras.ir=true, extras.id=true]
    kemertas: [agent=kemertas]
    kemertas_norm_only: [agent=kemertas, extras.ir=false, extras.id=false]
    kemertas_nonorm: [agent=kemertas, kemertas.max_norm=false]
    dbc_theirs: [agent=kemertas, kemertas.max_norm=false, extras.ir=false, extras.id=false]
    srl: [agent=srl]
overrides: [backbone=sac]
resources: {cpus: 1, gpus: 0, memory_gb: 2}
