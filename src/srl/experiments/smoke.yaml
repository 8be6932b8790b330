description: >-
  Two tiny runs for CI and for checking a cluster: DrQ-v2 and SRL from states on cartpole swing-up, 1500 frames.
axes:
  task: [dmc/cartpole_swingup]
  agent: [drqv2, srl]
  seed: [1]
overrides: [obs=states, frame_stack=1, num_train_frames=1500, num_seed_frames=500, max_episode_frames=250,
            eval_every_frames=500, num_eval_episodes=1, checkpoint_every_frames=500, batch_size=32, hidden_dim=32,
            feature_dim=16, replay_buffer_size=2000]
resources: {cpus: 1, gpus: 0, memory_gb: 1}
