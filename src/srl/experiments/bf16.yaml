description: >-
  Does bf16 autocast change what the agent learns? The quickstart setting (DrQ-v2 from states on cartpole
  swing-up) for 50k frames, fp32 and bf16 on the same seeds: 6 runs. Then
  `srl table runs/bf16 --protocol final --per-seed` and `srl plot runs/bf16 --seeds`.
axes:
  seed: [1, 2, 3]
  precision: [fp32, bf16]
overrides: [task=dmc/cartpole_swingup, obs=states, frame_stack=1, hidden_dim=256, num_train_frames=50000,
            eval_every_frames=10000, num_eval_episodes=5, "stddev_schedule=linear(1.0,0.1,25000)"]
resources: {cpus: 1, gpus: 0, memory_gb: 2}
