description: >-
  The behavioural-metric family from states with distractor dimensions, as Luo et al. 2025 benchmark it: SAC
  backbone, four DMC tasks, the state alone, with as many IID Gaussian distractors as state dimensions
  (N_m = 2), and with AR(1) distractors correlated over time (rho 0.9 per simulator step); the noisy settings
  are evaluated again out of distribution at three times the noise scale (ood_* columns). 3 seeds, seeds
  first: 4 tasks x 3 settings x 8 methods x 3 seeds = 288 runs, 500k frames each (a cluster job). Then
  `srl table runs/family_states` and `srl plot runs/family_states`.
axes:
  seed: [1, 2, 3]
  task: [dmc/cartpole_swingup, dmc/cheetah_run, dmc/finger_spin, dmc/walker_walk]
  distractors:
    clean: [noise_dims=1]
    iid: [noise_dims=2, "ood_eval=noise_scale=3"]
    ar1: [noise_dims=2, noise_kind=ar1, noise_correlation=0.9, "ood_eval=noise_kind=ar1 noise_correlation=0.9 noise_scale=3"]
  agent: [drqv2, srl, dbc, kemertas, mico, simsr, rap, deepmdp]
overrides: [backbone=sac, obs=states, frame_stack=1, num_train_frames=500000]
resources: {cpus: 1, gpus: 0, memory_gb: 2}
