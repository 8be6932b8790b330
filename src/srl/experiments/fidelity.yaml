description: >-
  The fidelity ablation at CPU scale: on the sparse Gym tasks with N_m = 2, at the budgets of the README's
  Figure 12 at CPU scale (8k cartpole and 12k pendulum steps, batch 128), SRL with each encoder step (summed with
  the critic's, a step of its own after it, before it) against Kemertas et al. with its own corrected steps, all
  on the SAC backbone; and SRL on the DrQ-v2 backbone (hidden 256, the exploration std decaying over a third of
  the budget; the SAC cells null the schedule, which acts on DrQ-v2 only) with each latent, the tanh trunk and its pre-tanh LayerNorm output. Seeds come first, so a sweep cut
  short still has every setting.
axes:
  seed: [1, 2, 3, 4, 5]
  setting:
    cartpole: [task=gym/continuous_cartpole, num_train_frames=8000, "stddev_schedule=linear(1.0,0.1,2667)"]
    pendulum: [task=gym/sparse_pendulum, num_train_frames=12000, "stddev_schedule=linear(1.0,0.1,4000)"]
  method:
    sac_srl_summed: [backbone=sac, agent=srl, srl.encoder_step=summed, stddev_schedule=null]
    sac_srl_after: [backbone=sac, agent=srl, srl.encoder_step=after, stddev_schedule=null]
    sac_srl_before: [backbone=sac, agent=srl, srl.encoder_step=before, stddev_schedule=null]
    sac_kemertas: [backbone=sac, agent=kemertas, stddev_schedule=null]
    drqv2_srl_trunk: [agent=srl, srl.latent=trunk, hidden_dim=256]
    drqv2_srl_pretanh: [agent=srl, srl.latent=pretanh, hidden_dim=256]
overrides: [noise_dims=2, batch_size=128]
resources: {cpus: 1, gpus: 0, memory_gb: 2}
