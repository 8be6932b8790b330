"""Every task of every suite by name, without importing the suites (a config loads in milliseconds): the names
``task=<suite>/<name>`` accepts, and the preset a task without a file of its own in ``conf/task/`` gets.
``tests/test_every_task.py`` checks these lists against dm_control, Meta-World and gymnasium-robotics.
"""

# dm_control.suite.ALL_TASKS as <domain>_<task> (ball_in_cup as cup, DrQ-v2's name), and one manipulation task.
DMC = (
    "acrobot_swingup", "acrobot_swingup_sparse", "cup_catch", "cartpole_balance", "cartpole_balance_sparse",
    "cartpole_swingup", "cartpole_swingup_sparse", "cartpole_two_poles", "cartpole_three_poles", "cheetah_run",
    "dog_stand", "dog_walk", "dog_trot", "dog_run", "dog_fetch", "finger_spin", "finger_turn_easy",
    "finger_turn_hard", "fish_upright", "fish_swim", "hopper_stand", "hopper_hop", "humanoid_stand",
    "humanoid_walk", "humanoid_run", "humanoid_run_pure_state", "humanoid_CMU_stand", "humanoid_CMU_walk",
    "humanoid_CMU_run", "lqr_lqr_2_1", "lqr_lqr_6_2", "manipulator_bring_ball", "manipulator_bring_peg",
    "manipulator_insert_ball", "manipulator_insert_peg", "pendulum_swingup", "point_mass_easy", "point_mass_hard",
    "quadruped_walk", "quadruped_run", "quadruped_escape", "quadruped_fetch", "reacher_easy", "reacher_hard",
    "stacker_stack_2", "stacker_stack_4", "swimmer_swimmer6", "swimmer_swimmer15", "walker_stand", "walker_walk",
    "walker_run",
    "reach_duplo",  # dm_control.manipulation's reach_duplo_vision, a DrQ-v2 task
)
# metaworld.ALL_V3_ENVIRONMENTS without the -v3.
METAWORLD = (
    "assembly", "basketball", "bin-picking", "box-close", "button-press-topdown", "button-press-topdown-wall",
    "button-press", "button-press-wall", "coffee-button", "coffee-pull", "coffee-push", "dial-turn", "disassemble",
    "door-close", "door-lock", "door-open", "door-unlock", "drawer-close", "drawer-open", "faucet-close",
    "faucet-open", "hammer", "hand-insert", "handle-press-side", "handle-press", "handle-pull-side", "handle-pull",
    "lever-pull", "peg-insert-side", "peg-unplug-side", "pick-out-of-hole", "pick-place", "pick-place-wall",
    "plate-slide-back-side", "plate-slide-back", "plate-slide-side", "plate-slide", "push-back", "push", "push-wall",
    "reach", "reach-wall", "shelf-place", "soccer", "stick-pull", "stick-push", "sweep-into", "sweep",
    "window-close", "window-open",
)
ADROIT = ("pen", "hammer", "door", "relocate")  # AdroitHand<Task>-v1
GYM = ("continuous_cartpole", "sparse_pendulum")  # srl.envs.gym_sparse

TASKS = {"dmc": DMC, "metaworld": METAWORLD, "adroit": ADROIT, "gym": GYM}
# The preset of a task without a file: DrQ-v2's 'medium' for DMC, the suite's own for the robotics suites.
SUITE_PRESET = {"dmc": "medium", "metaworld": "metaworld", "adroit": "adroit"}
