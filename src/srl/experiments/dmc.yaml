description: >-
  DeepMind Control from pixels: walker_walk, walker_run, quadruped_run and reacher_hard, SRL against DrM, DBC and
  DrQ-v2, 3 seeds, DrQ-v2's presets. srl plot runs/dmc overlays the published DrQ-v2 curves.
axes:
  task: [dmc/walker_walk, dmc/walker_run, dmc/quadruped_run, dmc/reacher_hard]
  agent: [drm, dbc, drqv2, srl]
  seed: [1, 2, 3]
overrides: [device=cuda, replay_device=same]
resources: {cpus: 4, gpus: 0.5, memory_gb: 24}
