description: >-
  The behavioural-metric family from pixels on the DrQ-v2 backbone, with the plain scene and with procedurally
  generated backgrounds (moving coloured shapes where the floor and sky are), evaluated in distribution and out
  of it (RGB-noise backgrounds, ood_* columns). 4 tasks x 2 settings x 8 methods x 3 seeds = 192 runs at the
  task presets' budgets, half a GPU each. Then `srl table runs/family_pixels` and `srl plot runs/family_pixels`.
axes:
  seed: [1, 2, 3]
  task: [dmc/cartpole_swingup, dmc/cheetah_run, dmc/finger_spin, dmc/walker_walk]
  background:
    plain: [background=none]
    shapes: [background=shapes, "ood_eval=eval_background=noise"]
  agent: [drqv2, srl, dbc, kemertas, mico, simsr, rap, deepmdp]
resources: {cpus: 2, gpus: 0.5, memory_gb: 8}
