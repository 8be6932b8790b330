import os
import subprocess
import sys

import pytest
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from srl.config import (_compose, _explain_hydra, _explain_omegaconf, _hydra_compose, _store, available, conf_dir,
                        load_config, load_shared_config)
from srl.errors import UserError
from srl.keys import schema

DRQV2_TASKS = """acrobot_swingup cartpole_balance cartpole_balance_sparse cartpole_swingup cartpole_swingup_sparse
cheetah_run cup_catch finger_spin finger_turn_easy finger_turn_hard hopper_hop hopper_stand humanoid_run
humanoid_stand humanoid_walk pendulum_swingup quadruped_run quadruped_walk reach_duplo reacher_easy reacher_hard
walker_run walker_stand walker_walk""".split()


def test_defaults_follow_table3():
    cfg = load_config([])
    assert cfg.task_name == "dmc/walker_walk" and cfg.agent.name == "drqv2"
    assert cfg.replay_buffer_size == 200_000 and cfg.batch_size == 512 and cfg.nstep == 3
    assert (cfg.frame_stack, cfg.action_repeat, cfg.discount, cfg.lr) == (3, 2, 0.99, 1e-4)
    assert (cfg.feature_dim, cfg.hidden_dim, cfg.critic_target_tau) == (50, 1024, 0.01)
    assert (cfg.num_seed_frames, cfg.num_eval_episodes) == (4000, 10)


def test_every_drqv2_task_has_a_preset():
    assert set(available("task")) >= {f"dmc/{name}" for name in DRQV2_TASKS}


@pytest.mark.parametrize("task,frames,schedule,batch", [
    ("dmc/walker_walk", 1_100_000, "linear(1.0,0.1,100000)", 512),
    ("dmc/walker_run", 3_100_000, "linear(1.0,0.1,500000)", 512),
    ("dmc/cartpole_swingup_sparse", 3_100_000, "linear(1.0,0.1,500000)", 256),
    ("dmc/humanoid_run", 30_100_000, "linear(1.0,0.1,2000000)", 256),
])
def test_task_presets(task, frames, schedule, batch):
    cfg = load_config([f"task={task}"])
    assert (cfg.num_train_frames, cfg.stddev_schedule, cfg.batch_size) == (frames, schedule, batch)


def test_overrides_win_over_presets():
    cfg = load_config(["task=dmc/walker_walk", "batch_size=64", "seed=3", "lr=3e-4"])
    assert (cfg.batch_size, cfg.seed, cfg.lr) == (64, 3, 3e-4)
    assert load_config(["task=dmc/humanoid_walk"]).lr == 8e-5


# Group choices, keys of the schema, of a method's section and of a preset, quoted values, nulls, lists, the same
# key twice, a key before the group that sets it, and what Hydra alone takes (+key, ~key).
COMPOSITIONS = [
    [],
    ["agent=srl", "task=dmc/walker_walk", "seed=3", "batch_size=512"],
    ["batch_size=64", "task=dmc/humanoid_walk", "lr=1e-3", "batch_size=32"],
    ["agent=kemertas", "backbone=sac", "task=gym/sparse_pendulum", "noise_dims=3", "extras.ir=false"],
    ["variant=srl_their_update", "task=gym/continuous_cartpole", "backbone=sac", "stddev_schedule=null"],
    ["agent=srl", "srl.T=3", "srl.latent=encoder", "stddev_schedule='linear(1.0,0.1,5000)'", "experiment=x_y"],
    ["task=metaworld/reach", "agent=drm", "drm.expectile=0.8", "ood_eval='noise_scale=2 noise_kind=ar1'"],
    ["agent=rap", "task=dmc/cartpole_swingup", "obs=states", "frame_stack=1", "runs_dir=/tmp/a b/runs"],
    ["+agent.extra=1", "seed=2"],
    ["~save_video", "agent=dbc"],
]


@pytest.mark.parametrize("overrides", COMPOSITIONS)
def test_a_composition_is_hydras_whole_composition(overrides):
    """load_config keeps Hydra's defaults list per choice of groups and sets the plain keys itself
    (config._compose): the result must be compose()'s, value for value and flag for flag."""
    _store()
    shortcut, whole = _compose(overrides), _hydra_compose.__wrapped__(tuple(overrides), None)
    assert OmegaConf.to_container(shortcut) == OmegaConf.to_container(whole)
    assert OmegaConf.is_struct(shortcut) == OmegaConf.is_struct(whole)
    assert _compose(overrides) is not shortcut  # a copy each time: a caller's change reaches no other


def test_a_preset_edited_in_the_same_process_composes_afresh():
    """A notebook's session that edits a preset between two srl.train calls (or two loads of a grid) gets the
    edited one, not the kept composition."""
    path = conf_dir() / "variant" / "edited_in_this_session.yaml"
    try:
        path.write_text("# @package _global_\nbatch_size: 64\n")
        assert load_config(["variant=edited_in_this_session", "seed=2"]).batch_size == 64
        shared = load_shared_config(["variant=edited_in_this_session"])  # a grid's setting, kept for its next load
        assert shared.batch_size == 64 and load_shared_config(["variant=edited_in_this_session"]) is shared
        written = path.stat().st_mtime_ns
        path.write_text("# @package _global_\nbatch_size: 96\n")
        os.utime(path, ns=(written + 10**9, written + 10**9))  # a coarse clock may not tick between the writes
        assert load_config(["variant=edited_in_this_session", "seed=3"]).batch_size == 96
        assert load_shared_config(["variant=edited_in_this_session"]).batch_size == 96
    finally:
        path.unlink(missing_ok=True)


@pytest.mark.parametrize("bad", [["agent=srl", "no_such_key=1"], ["batch_size=abc"], ["srl.no_such=2", "agent=srl"]])
def test_a_bad_key_or_value_says_what_hydras_whole_composition_says(bad):
    with pytest.raises(UserError) as shortcut:
        load_config(bad)
    try:
        OmegaConf.merge(OmegaConf.structured(schema()), _hydra_compose.__wrapped__(tuple(bad), None))
    except HydraException as error:
        assert str(shortcut.value) == _explain_hydra(error, bad)
    except OmegaConfBaseException as error:
        assert str(shortcut.value) == _explain_omegaconf(error)
    else:
        raise AssertionError(f"{bad} composed whole")


@pytest.mark.parametrize("overrides,words", [
    (["task=dmc/walker_fly"], "unknown task"),
    (["task=gym/foo"], "unknown task"),
    (["agent=ppo"], "unknown agent"),
    (["backbone=ppo"], "unknown backbone 'ppo': choose one of drqv2, sac"),
    (["drm.expectile=1.5"], "drm.expectile"),
    (["drm.min_perturb_factor=0.9", "drm.max_perturb_factor=0.5"], "exceeds drm.max_perturb_factor"),
    (["extras.ir_weight=-1"], "extras.ir_weight"),
    (["kemertas.ir_weight=2"], "now extras.ir_weight"),
    (["agent=mico", "extras.ir=true", "extras.ir_weight=1"], "read by dbc, kemertas, srl only"),
    (["agent=srl", "extras.id=true"], "extras.id_weight=0 adds nothing"),
    (["backbone=sac", "task=gym/continuous_cartpole", "stddev_schedule=linear(1.0,0.1,500)"],
     "acts on the DrQ-v2 backbone only"),
    (["stddev_schedule=null"], "without exploration"),
    (["variant=srl_theirs"], "unknown variant"),
    (["sac.actor_update_freq=0"], "sac.actor_update_freq"),
    (["batch_size=-4"], "batch_size"),
    (["batch_size=abc"], "batch_size"),
    (["frame_stack=0"], "frame_stack"),
    (["stddev_schedule=linear(1,2)"], "schedule"),
    (["discount=1.5"], "discount"),
    (["obs=rgbd"], "obs"),
    (["precision=fp8"], "precision"),
    (["no_such_key=1"], "unknown config key"),
    (["seed"], "key=value"),
    (["experiment=a/b"], "experiment"),
    (["srl.mu_c=0.1"], "below 2 srl.c1"),
    (["replay_buffer_size=4", "batch_size=2"], "replay_buffer_size"),
])
def test_bad_values_are_refused_with_one_sentence(overrides, words):
    with pytest.raises(UserError) as info:
        load_config(overrides)
    message = str(info.value)
    assert words in message
    assert "\n" not in message


@pytest.mark.parametrize("override,sentence", [
    ("num_train_frames=lots", "num_train_frames takes an integer, not 'lots'"),
    ("seed=1.5", "seed takes an integer, not 1.5"),
    ("lr=fast", "lr takes a number, not 'fast'"),
    ("use_tb=maybe", "use_tb takes true or false, not 'maybe'"),
    ("compile=1", "compile takes true or false, not '1'"),  # OmegaConf alone would read any integer as a bool
    ("sac.burst=2", "sac.burst takes true or false, not '2'"),
    ("srl.T=x", "srl.T takes an integer, not 'x'"),  # a method's section, typed by its own dataclass
    ("stddev_schedule=[1]", "stddev_schedule takes a string or null, not [1]"),
])
def test_a_wrong_type_names_the_key_and_the_type_it_takes(override, sentence):
    with pytest.raises(ValueError) as raised:  # a UserError, which a caller's except ValueError catches too
        load_config([override])
    assert type(raised.value) is UserError and str(raised.value) == sentence


def test_every_switch_takes_true_or_false_and_refuses_a_number():
    from srl.config import _structured

    switches = []

    def walk(node, prefix):
        for name in node:
            child = node._get_node(name)
            if OmegaConf.is_config(child):
                walk(child, f"{prefix}{name}.")
            elif child._metadata.ref_type is bool:
                switches.append(f"{prefix}{name}")

    walk(_structured(schema()), "")
    assert {"compile", "sac.burst", "use_tb"} <= set(switches)
    assert OmegaConf.select(load_config(["sac.burst=false"]), "sac.burst") is False
    for key in switches:  # refused before composing, so every key is cheap to try
        with pytest.raises(UserError, match=f"^{key} takes true or false, not '0'$"):
            load_config([f"{key}=0"])


def test_only_a_task_refusal_lists_the_suites():
    for override, listed in (("task=dmc/nope", True), ("agent=nope", False), ("backbone=nope", False)):
        with pytest.raises(UserError) as info:
            load_config([override])
        assert ("suites:" in str(info.value)) == listed, override


@pytest.mark.slow
def test_cli_prints_one_sentence_and_creates_nothing(tmp_path):
    result = subprocess.run([sys.executable, "-m", "srl.cli", "train", "task=dmc/nope", f"runs_dir={tmp_path}/r"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stderr.startswith("srl: error: unknown task 'dmc/nope'")
    assert len(result.stderr.strip().splitlines()) == 1
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "r").exists()


def test_the_quickstart_trains_srl_and_its_grid_runs_the_same_setting():
    from omegaconf import OmegaConf

    from srl.cli import QUICKSTART
    from srl.sweep.grid import load_grid

    cfg = load_config(QUICKSTART)
    assert (cfg.agent.name, cfg.task_name, cfg.obs, cfg.hidden_dim, cfg.experiment) == (
        "srl", "dmc/cartpole_swingup", "states", 256, "quickstart")
    runs = {(run.cfg.agent.name, run.cfg.seed): run for run in load_grid("quickstart").runs}
    assert set(runs) == {(agent, seed) for agent in ("drqv2", "srl") for seed in (1, 2, 3)}
    # The grid's SRL seed 1 is the run `srl train` makes, in the same directory; DrQ-v2 differs in its agent only.
    grid_srl = OmegaConf.to_container(runs["srl", 1].cfg)
    assert grid_srl == OmegaConf.to_container(cfg)
    from srl.training.rundir import run_directory

    assert runs["srl", 1].run_dir == run_directory(cfg)
    drqv2 = OmegaConf.to_container(runs["drqv2", 1].cfg)
    assert {k for k in drqv2 if drqv2[k] != grid_srl.get(k)} <= {"agent", "srl"}
