description: >-
  Does some reading of SRL keep it from slowing its backbone? The screen is the quickstart setting (cartpole
  swing-up from states, hidden 256, the exploration std decaying over 25k frames, 60k frames), seeds 1-3, one
  switch changed at a time from SRL's default, beside DrQ-v2 alone and two controls: srl.coef=0 (SRL's networks
  built and idle: the cost without the effect) and srl.target=margin_only (no transition term: the margins
  alone, every pair pulled to one distance): --only task=quickstart --only seed=1 (19 runs, about 70 min on
  2 cores), then seeds 2 and 3. The
  follow-up takes the readings the screen picks, with drqv2 and default beside them: seeds 4-5 of the quickstart,
  and the sparse tasks from states at 100k frames (checkpoint_every_frames=20000, so a run cut off resumes;
  --only task=cup_catch,swingup_sparse --only seed=1,2,3
  --only reading=drqv2,default,...). Seeds 6-10 are the confirmation's fresh seeds, never used to pick a
  reading: --only task=quickstart --only seed=6,7,8,9,10 --only reading=drqv2,default,coef01,latent_head
  (20 runs, about 70 min on 2 cores). Each slice's rows, probes and table: benchmarks/readings_tables.py (its
  docstring has the commands); the page is docs/experiments/srl-readings.md.
axes:
  seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  task:
    quickstart: [task=dmc/cartpole_swingup, num_train_frames=60000]
    cup_catch: [task=dmc/cup_catch, num_train_frames=100000]
    swingup_sparse: [task=dmc/cartpole_swingup_sparse, num_train_frames=100000]
  reading:
    drqv2: [agent=drqv2]
    default: [agent=srl]
    coef0: [agent=srl, srl.coef=0]
    margin_only: [agent=srl, srl.target=margin_only]
    latent_head: [agent=srl, srl.latent=head]
    latent_encoder: [agent=srl, srl.latent=encoder]
    latent_pretanh: [agent=srl, srl.latent=pretanh]
    coef05: [agent=srl, srl.coef=0.5]
    coef01: [agent=srl, srl.coef=0.1]
    step_before: [agent=srl, srl.encoder_step=before]
    mean_margin: [agent=srl, srl.target=mean_margin]
    consecutive: [agent=srl, srl.target=consecutive]
    eps_nll: [agent=srl, srl.eps_mode=nll]
    eps_fixed: [agent=srl, srl.eps_mode=fixed]
    probabilistic: [agent=srl, srl.model=probabilistic]
    T1: [agent=srl, srl.T=1]
    T3: [agent=srl, srl.T=3]
    mu_c02: [agent=srl, srl.mu_c=0.2, srl.c1=0.1]
    huber: [agent=srl, srl.distance=huber_elementwise]
    # RevBis (docs/methods/revbis.md) beside drqv2 and default of the same seeds at their batch of 256, so the
    # comparison is at one batch (docs/decisions.md#d54): --only task=quickstart --only seed=1,2,3,4,5
    # --only reading=revbis; revbis_b1024 is its code's batch of 1024 (about 4x the update cost)
    revbis: [agent=revbis, batch_size=256]
    revbis_b1024: [agent=revbis]
overrides: [obs=states, frame_stack=1, hidden_dim=256, eval_every_frames=10000, num_eval_episodes=5, "stddev_schedule=linear(1.0,0.1,25000)"]
resources: {cpus: 1, gpus: 0, memory_gb: 2}
