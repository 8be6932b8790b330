description: >-
  The probe study's pixel check: the sparse cartpole swing-up from pixels, DrQ-v2, SRL and DBC at their
  defaults on the DrQ-v2 backbone, one seed each, 20k frames, the exploration std decaying over the first 10k,
  batch 128 (a CPU concession: half the update time): 3 runs, about 2.7 h on 2 cores (DBC's alone is 2.7 h of a core). Then
  `srl probe runs/probe_pixels`.
axes:
  agent: [drqv2, srl, dbc]
  seed: [1]
overrides: [task=dmc/cartpole_swingup_sparse, num_train_frames=20000, eval_every_frames=10000, num_eval_episodes=5,
            "stddev_schedule=linear(1.0,0.1,10000)", batch_size=128]
resources: {cpus: 1, gpus: 0, memory_gb: 4}
