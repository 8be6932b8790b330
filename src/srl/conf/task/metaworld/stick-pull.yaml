# @package _global_
# Meta-World v3 stick-pull, a task of Table 4: the suite's preset, which is DrM's MetaWorld setup.
defaults:
  - /preset/metaworld
task_name: metaworld/stick-pull
