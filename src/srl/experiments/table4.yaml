description: >-
  Table 4 (and Figures 10, 11): the six MetaWorld tasks and Adroit pen and hammer, SRL against DrM, DBC and
  DrQ-v2 on the same backbone, 3 seeds, each task's preset budget. Then: srl table runs/table4; srl plot runs/table4.
axes:
  task: [metaworld/pick-place, metaworld/coffee-push, metaworld/stick-pull, metaworld/box-close,
         metaworld/coffee-pull, metaworld/soccer, adroit/pen, adroit/hammer]
  agent: [drm, dbc, drqv2, srl]
  seed: [1, 2, 3]
overrides: [device=cuda, replay_device=same]
resources: {cpus: 4, gpus: 0.5, memory_gb: 24}  # two runs per GPU; MetaWorld renders in its own process
