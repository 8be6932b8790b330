description: >-
  SRL, DBC and DrQ-v2 side by side from states on the sparse cartpole swing-up, every method at its defaults on
  the same backbone, in the quickstart's setting (MLP encoder, hidden 256, the exploration std decaying over 25k
  frames), 100k frames, 3 seeds: 9 runs, about 65 min on 2 cores. Then
  `srl table runs/objective_learning --protocol final --per-seed` and `srl plot runs/objective_learning --seeds`.
axes:
  seed: [1, 2, 3]
  agent: [drqv2, srl, dbc]
overrides: [task=dmc/cartpole_swingup_sparse, obs=states, frame_stack=1, hidden_dim=256, num_train_frames=100000,
            eval_every_frames=10000, num_eval_episodes=5, "stddev_schedule=linear(1.0,0.1,25000)"]
resources: {cpus: 1, gpus: 0, memory_gb: 2}
