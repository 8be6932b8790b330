description: >-
  Figure 12 at CPU scale: SRL against Kemertas et al. with and without their norm constraint, all on the SAC
  backbone, on the sparse Gym tasks with N_m = 1, 2, 3. The CPU concessions: 8k / 12k steps instead of
  50k / 100k (the exploration std decaying over a third of each), batch 128 instead of 512, hidden 256.
  5 seeds, seeds first: 90 runs, about 2.5 h on 2 cores. `srl sweep experiment=fig12` is the paper's setting.
  Then `srl table runs/fig12_cpu --protocol final --per-seed` and `srl plot runs/fig12_cpu --split noise_dims`.
axes:
  seed: [1, 2, 3, 4, 5]
  setting:
    cartpole: [task=gym/continuous_cartpole, num_train_frames=8000, "stddev_schedule=linear(1.0,0.1,2666)"]
    pendulum: [task=gym/sparse_pendulum, num_train_frames=12000, "stddev_schedule=linear(1.0,0.1,4000)"]
  noise_dims: [1, 2, 3]
  method:
    srl: [agent=srl]
    kemertas: [agent=kemertas]
    kemertas_nonorm: [agent=kemertas, kemertas.max_norm=false]
overrides: [backbone=sac, batch_size=128, hidden_dim=256]
resources: {cpus: 1, gpus: 0, memory_gb: 2}
