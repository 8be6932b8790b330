description: >-
  The main job, `srl train` with no arguments, against the backbone alone: SRL and DrQ-v2 from states on
  cartpole swing-up (MLP encoder, hidden 256, the exploration std decaying over 25k frames), 60k frames,
  seeds 1-3: 6 runs, about 20 minutes on 2 cores. Then `srl table runs/quickstart --protocol final --per-seed`
  and `srl plot runs/quickstart --seeds`.
axes:
  agent: [drqv2, srl]
  seed: [1, 2, 3]
overrides: [task=dmc/cartpole_swingup, obs=states, frame_stack=1, hidden_dim=256, num_train_frames=60000,
            eval_every_frames=10000, num_eval_episodes=5, "stddev_schedule=linear(1.0,0.1,25000)"]
resources: {cpus: 1, gpus: 0, memory_gb: 2}
