# @package _global_
# Meta-World v3 coffee-pull, a task of Table 4: the suite's preset, which is DrM's MetaWorld setup.
defaults:
  - /preset/metaworld
task_name: metaworld/coffee-pull
