"""The typed configuration behind the Hydra YAML files, and its validation.

``load_config(["agent=srl", "task=dmc/walker_walk", "seed=3"])`` composes ``conf/config.yaml`` with the
``agent`` and ``task`` groups and the overrides, checks every value against the schema (:func:`schema`), and raises
:class:`~srl.errors.UserError` with one sentence for anything wrong, before a run directory exists.
"""

import difflib
from dataclasses import dataclass, make_dataclass
from importlib import resources
from pathlib import Path
from typing import Optional

from hydra import compose, initialize_config_module
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from srl.agents.backbones.sac import SACConfig
from srl.agents.registry import methods
from srl.envs.catalog import SUITE_PRESET, TASKS
from srl.errors import UserError
from srl.schema import check_values, key, reference, section
from srl.utils.schedule import parse_schedule


@dataclass
class AgentConfig:
    name: str = key("drqv2", "the method: agent=<name> picks conf/agent/<name>.yaml, which sets it")


@dataclass
class BackboneConfig:
    name: str = key("drqv2", "the backbone: backbone=<name> picks conf/backbone/<name>.yaml, which sets it",
                    choices=("drqv2", "sac"))


@dataclass
class RunConfig:
    """Every key that is not a method's: the run, the environment, the loop, replay and the backbone. Defaults
    follow Table 3 of the SRL appendix on the DrQ-v2 backbone; task presets set frames and exploration."""

    # --- the run ---
    experiment: str = key("default", "first level of the run directory runs/<experiment>/<task>/<agent>/seed<k>")
    runs_dir: str = key("runs", "where run directories go")
    task_name: str = key("dmc/walker_walk", "set by the task preset (task=<suite>/<name>); not set by hand")
    seed: int = key(1, "seeds python, numpy, torch, the environments and the replay sampler")
    device: str = key("auto", "auto (CUDA if present), cpu, cuda, cuda:<index>")
    # --- environment ---
    obs: str = key("pixels", "pixels (uint8 3x84x84 frames) or states (the suite's state vector, MLP encoder)",
                   choices=("pixels", "states"))
    frame_stack: int = key(3, "frames (or states) stacked for the agent", least=1)
    action_repeat: int = key(2, "simulator steps per agent step", least=1)
    image_size: int = key(84, "rendered frame size", least=1)
    max_episode_frames: int = key(0, "shorter episodes than the suite's (0 = the suite's, DMC 1000, gym 200)", least=0)
    fast_render: bool = key(False, "smaller shadow map, persistent camera: about 1.7x faster, pixels differ by "
                            "about 0.05/255")
    msaa: bool = key(True, "false turns multisampling off: faster again, edges differ by about 0.7/255")
    sparsity: float = key(1.0, "gym suite: reward limits scaled by s in (0, 1] in the training env (1 = the "
                          "default task)", above=0, most=1)
    noise_dims: int = key(1, "gym suite: N_m; observations get (N_m - 1) x dim(S) fresh N(0, 1) distractor "
                          "dimensions (1 = none)", least=1)
    eval_sparse: bool = key(False, "gym suite: evaluate on the sparse task instead of the default one")
    camera: str = key("", "metaworld/adroit: the camera ('' = the suite's: corner2, vil_camera)")
    reward: str = key("dense", "metaworld/adroit: dense (MetaWorld's shaped reward; Adroit's on DrM's scale, its "
                      "sign error corrected), sparse (the success flag; Adroit's Sparse-v1), dense_raw (Adroit as "
                      "shipped)", choices=("dense", "sparse", "dense_raw"))
    metaworld_goals: str = key("fresh", "metaworld: fresh object and goal positions on every reset, seeded, as DrM "
                               "(_freeze_rand_vec = False); mt1: one of MT1's 50 configurations per reset",
                               choices=("fresh", "mt1"))
    proprio: bool = key(False, "adroit: fuse the 24-d hand state into actor and critic, DrM's way (the adroit "
                        "presets set it)")
    # --- training loop ---
    num_train_frames: int = key(1_100_000, "frames to train for (the task presets set it)", least=1)
    num_seed_frames: int = key(4000, "uniform random actions, no updates, for this many frames", least=0)
    eval_every_frames: int = key(10000, "frames between evaluations", least=1)
    num_eval_episodes: int = key(10, "episodes per evaluation", least=0)
    update_every_steps: int = key(2, "one gradient step every this many agent steps", least=1)
    num_envs: int = key(1, "training environments stepped together in worker processes; the same updates per "
                        "agent step", least=1)
    env_processes: Optional[bool] = key(None, "null (auto): a worker process per environment when num_envs > 1 "
                                        "and always for MetaWorld and Adroit; true: always; false: in the "
                                        "trainer's process (num_envs=1 only)")
    # --- replay ---
    replay_buffer_size: int = key(200_000, "transitions kept (Table 3; DrQ-v2: 1e6)", least=1)
    replay_device: str = key("cpu", "cpu, or same (the training device: keeps frames on the GPU)",
                             choices=("cpu", "same"))
    device_pipeline: Optional[bool] = key(None, "sampling without a host sync and augmentation by one gather; "
                                          "null (auto): on when the replay lives on a GPU")
    nstep: int = key(3, "n-step returns (Table 3 keeps 3 for walker too; DrQ-v2 used 1 there)", least=1)
    batch_size: int = key(256, "batch size (512 for walker_walk and walker_run, Table 3)", least=1)
    discount: float = key(0.99, "the discount", least=0, most=1)
    # --- DrQ-v2 backbone ---
    lr: float = key(1e-4, "Adam's rate for encoder, actor and critic", above=0)
    feature_dim: int = key(50, "actor and critic trunk width", least=1)
    hidden_dim: int = key(1024, "actor and critic MLP width", least=1)
    critic_target_tau: float = key(0.01, "EMA rate of the target critic", above=0, most=1)
    stddev_schedule: str = key("linear(1.0,0.1,100000)", "exploration std in agent steps: a number, "
                               "linear(init,final,steps) or step_linear(init,final1,steps1,final2,steps2)")
    stddev_clip: float = key(0.3, "clip of the smoothing noise in the target and the actor loss", least=0)
    precision: str = key("fp32", "fp32, or bf16 (autocast of the networks; losses stay fp32)",
                         choices=("fp32", "bf16"))
    channels_last: bool = key(True, "NHWC memory format for the conv encoder (faster on CPU and GPU)")
    compile: bool = key(False, "torch.compile of the update (losses, backward, optimiser steps)")
    cuda_graphs: bool = key(True, "with compile on CUDA: replay the compiled update as CUDA graphs")
    capturable: bool = key(True, "on CUDA: Adam's state and step count on the device (fused when eager)")
    # --- outputs ---
    save_video: bool = key(False, "a GIF of the first evaluation episode")
    use_tb: bool = key(True, "TensorBoard events")
    save_checkpoint: bool = key(True, "keep checkpoint.pt (resumable runs)")
    checkpoint_every_frames: int = key(100_000, "frames between checkpoints", least=1)
    agent: AgentConfig = section(AgentConfig, "the method")
    backbone: BackboneConfig = section(BackboneConfig, "the backbone")
    sac: SACConfig = section(SACConfig, "the SAC backbone's keys")


_schemas = {}


def schema():
    """The full schema: the run's keys and a section per registered method that has keys (made again when a
    method registers later, as the README's worked example does)."""
    sections = tuple((m.name, m.section) for m in methods().values() if m.section)
    if sections not in _schemas:
        extra = [(name, cls, section(cls, methods()[name].summary)) for name, cls in sections]
        _schemas[sections] = make_dataclass("Config", extra, bases=(RunConfig,))
    return _schemas[sections]


def __getattr__(name):
    if name == "Config":  # srl.config.Config: the schema of the methods registered now
        return schema()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def keys_reference():
    """Every key of the schema as Markdown, the text of docs/config-keys.md (``srl keys``)."""
    sections = {"": ("The run", "Environment, training loop, replay and the DrQ-v2 backbone. Task presets (`task=`) "
                     "set frames and exploration; `agent=` and `backbone=` pick a method and a backbone."),
                "agent": ("`agent`", "Set by `agent=<name>`: " + ", ".join(f"`{n}`" for n in methods()) + "."),
                "backbone": ("`backbone`", "Set by `backbone=<name>`."),
                "sac": ("`sac.*`: the SAC backbone", "Read with `backbone=sac` only.")}
    for m in methods().values():
        if m.section is not None:
            sections[m.name] = (f"`{m.name}.*`", f"Read with `agent={m.name}` only: {m.summary}.")
    header = ("# Config keys\n\nGenerated by `srl keys` from the typed schema (`srl/config.py` and each method's "
              "section in its own file); edit the schema, not this page. Any key takes a command-line override, "
              "`key=value` or `section.key=value`; `null` means unset.\n\n")
    return header + reference(schema(), sections)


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
