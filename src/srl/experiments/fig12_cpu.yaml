description: >-
  Figure 12 at CPU scale, as the paper ran it: SRL inserted into Kemertas et al.'s framework (the SAC backbone),
  under both readings of that sentence (docs/experiments/fig12.md). Their method's 2 x 2 (norm, and their
  intrinsic reward + inverse dynamics, each on or off; both off is plain DBC as their code runs it), SRL as their
  update steps it (variant=srl_their_update) bare and with their IR + ID, and SRL at its own defaults, on the
  sparse Gym tasks with N_m = 1, 2. The CPU concessions: 8k / 12k steps instead of 50k / 100k, batch 128 instead
  of 512. 5 seeds, seeds first, so a slice (--only seed=1) covers every cell: 140 runs, 28 a seed, about 50 min a
  seed on 2 cores. Then `srl stats runs/fig12_cpu` and `srl plot runs/fig12_cpu --split noise_dims`.
axes:
  seed: [1, 2, 3, 4, 5]
  setting:
    cartpole: [task=gym/continuous_cartpole, num_train_frames=8000]
    pendulum: [task=gym/sparse_pendulum, num_train_frames=12000]
  noise_dims: [1, 2]
  method:
    srl_theirs: [variant=srl_their_update]
    srl_theirs_ir_id: [variant=srl_their_update, extras.ir=true, extras.id=true]
    kemertas: [agent=kemertas]
    kemertas_norm_only: [agent=kemertas, extras.ir=false, extras.id=false]
    kemertas_nonorm: [agent=kemertas, kemertas.max_norm=false]
    dbc_theirs: [agent=kemertas, kemertas.max_norm=false, extras.ir=false, extras.id=false]
    srl: [agent=srl]
overrides: [backbone=sac, batch_size=128, hidden_dim=256]
resources: {cpus: 1, gpus: 0, memory_gb: 2}
