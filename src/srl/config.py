"""Composing a run's configuration and checking it: Hydra's YAML files over the typed schema (``srl/keys.py``).

``load_config(["agent=srl", "task=dmc/walker_walk", "seed=3"])`` composes ``conf/config.yaml`` with the
``agent`` and ``task`` groups and the overrides, checks every value against the schema (:func:`schema`), and raises
:class:`~srl.errors.UserError` with one sentence for anything wrong, before a run directory exists.
"""

import difflib
from importlib import resources
from pathlib import Path

from hydra import compose, initialize_config_module
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from srl.agents.registry import methods
from srl.envs.catalog import SUITE_PRESET, TASKS
from srl.errors import UserError
from srl.keys import schema
from srl.schema import check_values
from srl.utils.schedule import parse_schedule


def conf_dir():
    return Path(str(resources.files("srl") / "conf"))


def available(group):
    """Names of the options of a config group, e.g. ``available("task")`` -> ['adroit/door', ...]: its files,
    and for ``task`` every task of every suite (srl/envs/catalog.py)."""
    root = conf_dir() / group
    names = {str(p.relative_to(root).with_suffix("")) for p in root.rglob("*.yaml")}
    if group == "task":
        names |= {f"{suite}/{name}" for suite, tasks in TASKS.items() for name in tasks}
    if group == "agent":
        names |= set(methods())
    return sorted(names)


def _store():
    """The schema, and a preset for every task without a file of its own (its suite's), in Hydra's ConfigStore."""
    store = ConfigStore.instance()
    store.store(name="schema", node=schema())
    for name in methods():  # a method without a file in conf/agent/ gets the preset that names it
        if not (conf_dir() / "agent" / f"{name}.yaml").is_file():
            store.store(group="agent", name=name, package="_global_", node={"agent": {"name": name}})
    root = conf_dir() / "task"
    for suite, tasks in TASKS.items():
        for name in tasks:
            if not (root / suite / f"{name}.yaml").is_file():
                store.store(group=f"task/{suite}", name=name, package="_global_",
                            node={"defaults": [f"/preset/{SUITE_PRESET[suite]}"], "task_name": f"{suite}/{name}"})


def load_config(overrides=()):
    overrides = [_quote_call(override) for override in overrides]
    _check_group_choices(overrides)
    GlobalHydra.instance().clear()
    _store()
    try:
        with initialize_config_module(config_module="srl.conf", version_base="1.3"):
            composed = compose(config_name="config", overrides=overrides)
    except HydraException as error:
        raise UserError(_explain_hydra(error, overrides)) from None
    finally:
        GlobalHydra.instance().clear()
    try:
        cfg = OmegaConf.merge(OmegaConf.structured(schema()), composed)
    except OmegaConfBaseException as error:
        raise UserError(_explain_omegaconf(error)) from None
    validate(cfg)
    OmegaConf.set_readonly(cfg, True)
    return cfg


def validate(cfg):
    """Refuse values that would fail later, or silently train something other than what was asked: first each
    key against its declaration (allowed values, bounds), then the rules between keys, then the method's own."""
    check_values(cfg, schema())
    if 0 < cfg.max_episode_frames < cfg.action_repeat:
        raise UserError(f"max_episode_frames={cfg.max_episode_frames} is shorter than one agent step "
                        f"(action_repeat={cfg.action_repeat})")
    if cfg.num_envs > 1 and cfg.env_processes is False:
        raise UserError(f"num_envs={cfg.num_envs} steps its environments in worker processes: drop "
                        "env_processes=false")
    if cfg.device != "auto" and not (cfg.device == "cpu" or cfg.device.startswith("cuda")):
        raise UserError(f"device={cfg.device} must be auto, cpu, cuda or cuda:<index>")
    method = methods()[cfg.agent.name]
    lookahead = max(cfg.nstep, method.lookahead(cfg))
    if cfg.replay_buffer_size <= lookahead + cfg.frame_stack:
        raise UserError(f"replay_buffer_size={cfg.replay_buffer_size} cannot hold one sample: make it larger "
                        f"than max(nstep, srl.T) + frame_stack ({lookahead + cfg.frame_stack})")
    if cfg.replay_buffer_size // cfg.num_envs <= lookahead + cfg.frame_stack:
        raise UserError(f"replay_buffer_size={cfg.replay_buffer_size} leaves {cfg.replay_buffer_size // cfg.num_envs} "
                        f"entries to each of num_envs={cfg.num_envs} environments, too few for one sample: raise it "
                        "or lower num_envs")
    if cfg.batch_size > cfg.replay_buffer_size:
        raise UserError(f"batch_size={cfg.batch_size} exceeds replay_buffer_size={cfg.replay_buffer_size}")
    if "/" in cfg.experiment or cfg.experiment in ("", ".", ".."):
        raise UserError(f"experiment={cfg.experiment!r} must be a plain name without '/'")
    parse_schedule(cfg.stddev_schedule)
    if cfg.compile and cfg.backbone.name == "sac":
        raise UserError("compile=true compiles the DrQ-v2 backbone's update and the SAC backbone's runs eagerly: "
                        "pass compile=false with backbone=sac")
    _validate_gym(cfg)
    _validate_robotics(cfg)
    _validate_method(cfg, method)


def _validate_method(cfg, method):
    if cfg.backbone.name not in method.backbones:
        raise UserError(f"agent={method.name} runs on the {' and '.join(method.backbones)} backbone only: drop "
                        f"backbone={cfg.backbone.name}")
    if cfg.compile and not method.compiles:
        raise UserError(f"compile=true covers the DrQ-v2 backbone and its objectives, not agent={method.name}'s "
                        f"mechanism (host-side hooks): pass compile=false with agent={method.name}")
    if cfg.backbone.name == "sac" and cfg.proprio:
        raise UserError("the SAC backbone fuses no proprioception: pass proprio=false with backbone=sac")
    for each in methods().values():  # every section checks itself, read or not: a wrong value is a typo either way
        if each.check is not None:
            each.check(cfg)


def _validate_gym(cfg):
    if cfg.task_name.partition("/")[0] == "gym":
        if cfg.save_video:
            raise UserError("the gym suite has no renderer, so it cannot save videos: set save_video=false")
        return
    changed = [key for key, default in (("sparsity", 1.0), ("noise_dims", 1), ("eval_sparse", False))
               if cfg[key] != default]
    if changed:
        raise UserError(f"{changed[0]}={cfg[changed[0]]} applies to the gym suite only: drop it for {cfg.task_name}")


def _validate_robotics(cfg):
    suite = cfg.task_name.partition("/")[0]
    if suite != "metaworld" and cfg.metaworld_goals != "fresh":
        raise UserError(f"metaworld_goals={cfg.metaworld_goals} applies to the metaworld suite only: drop it for "
                        f"{cfg.task_name}")
    if suite not in ("metaworld", "adroit"):
        for key, default in (("camera", ""), ("reward", "dense")):
            if cfg[key] != default:
                raise UserError(f"{key}={cfg[key]} applies to the metaworld and adroit suites only: drop it for "
                                f"{cfg.task_name}")
    if cfg.proprio and suite != "adroit":
        raise UserError(f"proprio=true fuses Adroit's hand state; {cfg.task_name} has none: drop it")
    if cfg.proprio and cfg.obs == "states":
        raise UserError("proprio=true fuses the hand state into pixel agents, and Adroit's state vector already "
                        "holds it: pass proprio=false with obs=states")
    if cfg.reward == "dense_raw" and suite != "adroit":
        raise UserError("reward=dense_raw (the reward as gymnasium-robotics ships it) exists for adroit tasks only")


def _quote_call(override):
    """``stddev_schedule=linear(1,0.1,500)`` as DrQ-v2 users type it; Hydra's grammar wants it quoted."""
    key, sep, value = override.partition("=")
    if sep and "(" in value and value[:1] not in "'\"":
        return f"{key}='{value}'"
    return override


def _check_group_choices(overrides):
    for override in overrides:
        if "=" not in override:
            raise UserError(f"override {override!r} is not key=value (for example seed=3)")
        key, _, value = override.partition("=")
        key = key.lstrip("+~")
        if key in ("agent", "backbone") and value not in available(key):
            raise UserError(f"unknown {key} {value!r}: choose one of {', '.join(available(key))}")
        if key == "task" and value not in available("task"):
            tasks = available("task")
            close = difflib.get_close_matches(value, tasks, n=3)
            hint = f"did you mean {' or '.join(close)}? " if close else ""
            raise UserError(f"unknown task {value!r}: {hint}a task is <suite>/<name>, every task of dm_control's suite, "
                            f"Meta-World v3 and Adroit by its name (suites: {', '.join(sorted(TASKS))})")


def _explain_hydra(error, overrides):
    for override in overrides:
        key = override.partition("=")[0].lstrip("+~")
        if key not in ("agent", "task") and not _is_config_key(key):
            return f"unknown config key {key!r}: the keys are listed in docs/config-keys.md (srl keys)"
    return f"the configuration does not compose: {str(error).strip().splitlines()[0]}"


def _is_config_key(dotted):
    node = OmegaConf.structured(schema())
    for part in dotted.split("."):
        if not OmegaConf.is_config(node) or part not in node:
            return False
        node = node[part]
    return True


def _explain_omegaconf(error):
    key = getattr(error, "full_key", None) or "a value"
    message = str(error).splitlines()[0]
    if "could not be converted" in message or "Invalid type" in message or "Value '" in message:
        return f"{key} has the wrong type: {message}"
    return f"{key}: {message}"
