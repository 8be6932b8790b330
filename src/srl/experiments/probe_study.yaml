description: >-
  What the representations learn, measured by `srl probe`: the behavioural-metric family and the backbone alone on
  the sparse Gym tasks with N_m = 1, 2, 3, in the setting of the README's Figure 12 at CPU scale (the SAC backbone,
  8k / 12k steps, batch 128, hidden 256), 3 seeds, seeds first, weights kept every 2k steps: 144 runs of the 8 methods, about
  8 h on 2 cores, and RevBis' 18 (162 in all); `--only seed=1 --only setting=cartpole` and so on runs it a slice at a time (24 runs, 75 to 80 min). Then `srl probe runs/probe_study` and `srl probe runs/probe_study --over-training`.
  RevBis (agent=revbis, the grid's batch of 128 over its preset's 1024) came after the 144: its slice beside SAC alone, SRL
  and Kemertas et al. on one pool of states is --only noise_dims=2 --only agent=drqv2,srl,kemertas,revbis (24 runs).
axes:
  seed: [1, 2, 3]
  setting:
    cartpole: [task=gym/continuous_cartpole, num_train_frames=8000]
    pendulum: [task=gym/sparse_pendulum, num_train_frames=12000]
  noise_dims: [1, 2, 3]
  agent: [drqv2, srl, dbc, kemertas, mico, simsr, rap, deepmdp, revbis]
overrides: [backbone=sac, batch_size=128, hidden_dim=256, keep_weights_every_frames=2000]
resources: {cpus: 1, gpus: 0, memory_gb: 2}
