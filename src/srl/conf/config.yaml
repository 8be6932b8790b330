# srl's composition: the typed schema (srl/keys.py and each method's section, where every key's default, help
# and allowed values live), then the presets of a method, a task and a backbone. Override on the command line as
# DrQ-v2 users do: srl train agent=srl task=dmc/walker_walk seed=3 batch_size=512
defaults:
  - schema
  - _self_
  - agent: drqv2
  - task: dmc/walker_walk
  - backbone: drqv2  # after the task: backbone=sac sets its own learning rates and widths
  - variant: null  # a named combination of a method's keys (conf/variant/): variant=srl_their_update
