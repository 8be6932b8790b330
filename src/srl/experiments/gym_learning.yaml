description: >-
  DrQ-v2 and SRL on the sparse Gym tasks with N_m = 1 and 3 distractor multiples, from the task presets with two
  CPU concessions: hidden 256 (at 1024 one update takes ~170 ms on one core) and 20k / 30k frames instead of
  50k / 100k, the exploration std decaying over a third of each. 3 seeds, seeds first so that a sweep cut short
  has every setting: 24 runs, about 100 min on 2 cores. Then
  `srl table runs/gym_learning --protocol final --per-seed` and `srl plot runs/gym_learning --split noise_dims`.
axes:
  seed: [1, 2, 3]
  setting:
    cartpole: [task=gym/continuous_cartpole, num_train_frames=20000, "stddev_schedule=linear(1.0,0.1,6666)"]
    pendulum: [task=gym/sparse_pendulum, num_train_frames=30000, "stddev_schedule=linear(1.0,0.1,10000)"]
  noise_dims: [1, 3]
  agent: [drqv2, srl]
overrides: [hidden_dim=256]
resources: {cpus: 1, gpus: 0, memory_gb: 2}
