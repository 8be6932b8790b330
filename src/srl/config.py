"""Composing a run's configuration and checking it: Hydra's YAML files over the typed schema (``srl/keys.py``).

``load_config(["agent=srl", "task=dmc/walker_walk", "seed=3"])`` composes ``conf/config.yaml`` with the
``agent`` and ``task`` groups and the overrides, checks every value against the schema (:func:`schema`), and raises
:class:`~srl.errors.UserError` with one sentence for anything wrong, before a run directory exists.
"""

import copy
import difflib
import functools
import re
import shlex
from importlib import resources
from pathlib import Path

from hydra import compose, initialize_config_module
from hydra.core.config_store import ConfigStore
from hydra._internal.config_loader_impl import ConfigLoaderImpl  # Hydra's own step for key=value (see _compose)
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException, ValidationError

from srl.agents.objectives.extras import resolve as resolve_extras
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


_stored_for = None


def _store():
    """The schema, and a preset for every task without a file of its own (its suite's), in Hydra's ConfigStore:
    once per process, and again when a method registers (which makes a new schema), since storing them costs a
    quarter of a composition and the store outlives Hydra's own state. Returns what it holds (the schema and the
    methods), which keys the kept compositions."""
    global _stored_for
    key = (schema(), tuple(methods()))
    if _stored_for == key:
        return key
    store = ConfigStore.instance()
    store.store(name="schema", node=schema())
    for name, method in methods().items():  # a method without a file in conf/agent/ gets the preset that names it
        if not (conf_dir() / "agent" / f"{name}.yaml").is_file():
            store.store(group="agent", name=name, package="_global_", node={"agent": {"name": name}, **method.preset})
    root = conf_dir() / "task"
    for suite, tasks in TASKS.items():
        for name in tasks:
            if not (root / suite / f"{name}.yaml").is_file():
                store.store(group=f"task/{suite}", name=name, package="_global_",
                            node={"defaults": [f"/preset/{SUITE_PRESET[suite]}"], "task_name": f"{suite}/{name}"})
    _stored_for = key
    return key


def load_config(overrides=()):
    overrides = [_quote_call(override) for override in overrides]
    _check_group_choices(overrides)
    try:
        _check_switches(overrides)
        composed = _compose(overrides)
    except HydraException as error:
        raise UserError(_explain_hydra(error, overrides)) from None
    try:
        cfg = OmegaConf.merge(_structured(schema()), composed)  # merge copies it: the cached one stays as it is
    except OmegaConfBaseException as error:
        raise UserError(_explain_omegaconf(error)) from None
    validate(cfg)
    OmegaConf.set_readonly(cfg, True)
    return cfg


def load_shared_config(overrides=()):
    """``load_config``'s result, kept per override list: read-only and shared by every caller, so a process that
    loads a grid again (a sweep's status, a test, a notebook) composes each of its settings once."""
    return _load_shared(tuple(overrides), (_store(), _conf_files()))


@functools.lru_cache(maxsize=1024)
def _load_shared(overrides, stamp):
    return load_config(list(overrides))


GROUPS = ("agent", "task", "backbone", "variant", "preset", "schema")
PLAIN_KEY = re.compile(r"[A-Za-z_]\w*(\.\w+)*")


def _compose(overrides):
    """Hydra's composition of conf/config.yaml with ``overrides``. Hydra builds the defaults list from the group
    choices (agent=, task=, ...) and then sets each plain key=value on the result; the first part, most of the
    cost, is kept per choice of groups (a grid's cells, a test's runs share a few), and the second is Hydra's own
    step (``ConfigLoaderImpl._apply_overrides_to_config``) on a copy, so the result is the one compose gives
    (tests/test_config.py compares the two). Anything but plain key=value (``+key``, ``~key``, sweeps, hydra.*)
    composes whole."""
    parsed = OverridesParser.create().parse_overrides(overrides=overrides)
    plain = [o for o in parsed if not (o.is_add() or o.is_force_add() or o.is_delete() or o.is_sweep_override())
             and o.package is None and PLAIN_KEY.fullmatch(o.key_or_group) and o.key_or_group not in GROUPS
             and not o.key_or_group.startswith("hydra")]
    choices = tuple(o.input_line for o in parsed if o not in plain)
    cfg = copy.deepcopy(_hydra_compose(choices, (_store(), _conf_files())))
    ConfigLoaderImpl._apply_overrides_to_config(plain, cfg)
    return cfg


@functools.lru_cache(maxsize=8)
def _structured(config_class):
    return OmegaConf.structured(config_class)


def _conf_files():
    """Each preset file and when it last changed: a preset edited in a notebook's session composes afresh."""
    return tuple((str(path), path.stat().st_mtime_ns) for path in sorted(conf_dir().rglob("*.yaml")))


@functools.lru_cache(maxsize=128)
def _hydra_compose(overrides, stamp):
    """compose() itself; ``stamp`` (what the ConfigStore holds, the preset files and their times) keys the cache,
    so a method registered later or a preset edited composes afresh. The result is shared: copy it before
    changing it."""
    GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module="srl.conf", version_base="1.3"):
            return compose(config_name="config", overrides=list(overrides))
    finally:
        GlobalHydra.instance().clear()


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
    _validate_exploration(cfg)
    if cfg.compile and cfg.backbone.name == "sac":
        raise UserError("compile=true compiles the DrQ-v2 backbone's update and the SAC backbone's runs eagerly: "
                        "pass compile=false with backbone=sac")
    if cfg.use_wandb:
        try:
            import wandb  # noqa: F401  (only here: a run without it does not pay for the import)
        except ImportError:
            raise UserError('use_wandb=true needs Weights & Biases, which is not installed: pip install -e ".[wandb]" '
                            "or drop use_wandb") from None
    _validate_gym(cfg)
    _validate_distractors(cfg)
    _validate_robotics(cfg)
    _validate_method(cfg, method)
    if cfg.ood_eval:
        ood_config(cfg)


def _validate_exploration(cfg):
    """DrQ-v2 explores with a scheduled std; SAC's policy learns its own, so a schedule there would act on nothing."""
    if cfg.backbone.name == "sac":
        if cfg.stddev_schedule is not None:
            raise UserError(f"stddev_schedule={cfg.stddev_schedule} acts on the DrQ-v2 backbone only (SAC's policy "
                            "learns its own std): drop it with backbone=sac")
        return
    if cfg.stddev_schedule is None:
        raise UserError("stddev_schedule=null leaves the DrQ-v2 backbone without exploration: give a schedule, for "
                        "example stddev_schedule=linear(1.0,0.1,100000)")
    parse_schedule(cfg.stddev_schedule)


def _validate_method(cfg, method):
    if cfg.backbone.name not in method.backbones:
        raise UserError(f"agent={method.name} runs on the {' and '.join(method.backbones)} backbone only: drop "
                        f"backbone={cfg.backbone.name}")
    if cfg.compile and not method.compiles:
        checked = ", ".join(sorted(name for name, each in methods().items()
                                   if each.compiles and name not in ("none", "drqv2")))
        what = ("mechanism (host-side hooks)" if method.mechanism
                else f"objective (compiled updates are checked against eager ones for the backbone alone and "
                     f"{checked} only)")
        raise UserError(f"compile=true covers the DrQ-v2 backbone and some of its objectives, not agent={method.name}'s "
                        f"{what}: pass compile=false with agent={method.name}")
    if cfg.backbone.name == "sac" and cfg.proprio:
        raise UserError("the SAC backbone fuses no proprioception: pass proprio=false with backbone=sac")
    resolve_extras(cfg, method)
    for each in methods().values():  # every section checks itself, read or not: a wrong value is a typo either way
        if each.check is not None:
            each.check(cfg)


def _validate_gym(cfg):
    if cfg.task_name.partition("/")[0] == "gym":
        if cfg.save_video:
            raise UserError("the gym suite has no renderer, so it cannot save videos: set save_video=false")
        return
    changed = [key for key, default in (("sparsity", 1.0), ("eval_sparse", False)) if cfg[key] != default]
    if changed:
        raise UserError(f"{changed[0]}={cfg[changed[0]]} applies to the gym suite only: drop it for {cfg.task_name}")


NOISE_KEYS = {"noise_scale": 1.0, "noise_kind": "iid", "noise_correlation": 0.0}
BACKGROUND_KEYS = {"background": "none", "eval_background": "", "background_dir": ""}


def _validate_distractors(cfg):
    suite = cfg.task_name.partition("/")[0]
    if cfg.noise_kind == "ar1" and not 0 < cfg.noise_correlation < 1:
        raise UserError(f"noise_kind=ar1 needs noise_correlation in (0, 1), not {cfg.noise_correlation} (1 would be "
                        "a random walk, with no stationary scale)")
    if cfg.noise_kind == "iid" and cfg.noise_correlation != 0:
        raise UserError(f"noise_correlation={cfg.noise_correlation} correlates noise_kind=ar1 distractors only: "
                        "add noise_kind=ar1")
    if cfg.noise_dims > 1 and suite not in ("gym", "dmc"):
        raise UserError(f"noise_dims={cfg.noise_dims} applies to the gym and dmc suites only: drop it for "
                        f"{cfg.task_name}")
    if cfg.noise_dims > 1 and cfg.obs != "states":
        raise UserError(f"noise_dims={cfg.noise_dims} appends dimensions to state vectors, and obs={cfg.obs} has "
                        "none: set obs=states, or use background= for pixel distractors")
    changed = [key for key, default in NOISE_KEYS.items() if cfg[key] != default]
    if changed and cfg.noise_dims == 1:
        raise UserError(f"{changed[0]}={cfg[changed[0]]} shapes distractor dimensions, and noise_dims=1 adds none: "
                        "set noise_dims to 2 or more")
    changed = [key for key, default in BACKGROUND_KEYS.items() if cfg[key] != default]
    if changed and (suite != "dmc" or cfg.obs != "pixels"):
        raise UserError(f"{changed[0]}={cfg[changed[0]]} replaces the background of dmc pixels only: drop it for "
                        f"{cfg.task_name} with obs={cfg.obs}")
    videos = "video" in (cfg.background, cfg.eval_background)
    if videos and not (cfg.background_dir and Path(cfg.background_dir).expanduser().is_dir()):
        raise UserError(f"background=video reads the images and videos of background_dir, and "
                        f"{cfg.background_dir!r} is not a folder")
    if cfg.background_dir and not videos:
        raise UserError(f"background_dir={cfg.background_dir} is read by background=video (or "
                        "eval_background=video) only")


OOD_KEYS = ("noise_dims", *NOISE_KEYS, *BACKGROUND_KEYS)


def ood_config(cfg):
    """The configuration of the out-of-distribution evaluation env: ``cfg`` with ``cfg.ood_eval``'s overrides,
    checked as a run's own would be; refused in one sentence if it changes anything but the distractors, the
    agent's input shape, or nothing at all."""
    tokens = shlex.split(cfg.ood_eval)
    for token in tokens:
        key, sep, _ = token.partition("=")
        if not sep or key not in OOD_KEYS:
            raise UserError(f"ood_eval={cfg.ood_eval!r}: {token!r} is not one of the distractor keys "
                            f"({', '.join(OOD_KEYS)}) set as key=value")
    try:
        ood = OmegaConf.merge(cfg, OmegaConf.from_dotlist(tokens), {"ood_eval": ""})
        validate(ood)
    except OmegaConfBaseException as error:
        raise UserError(f"ood_eval={cfg.ood_eval!r}: {_explain_omegaconf(error)}") from None
    except UserError as error:
        raise UserError(f"ood_eval={cfg.ood_eval!r}: {error}") from None
    if ood.noise_dims != cfg.noise_dims:
        raise UserError(f"ood_eval={cfg.ood_eval!r} changes the agent's input size (noise_dims={cfg.noise_dims} -> "
                        f"{ood.noise_dims}): change noise_scale, noise_kind or noise_correlation instead")
    if _evaluated_distractors(ood) == _evaluated_distractors(cfg):
        raise UserError(f"ood_eval={cfg.ood_eval!r} evaluates the same distractors as the evaluation itself: change "
                        "one of its settings (eval_background applies before background)")
    return ood


def _evaluated_distractors(cfg):
    return (*(cfg[key] for key in ("noise_dims", *NOISE_KEYS, "background_dir")),
            cfg.eval_background or cfg.background)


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
    """``stddev_schedule=linear(1,0.1,500)`` as DrQ-v2 users type it, and ``ood_eval=noise_scale=2 noise_kind=ar1``
    as a shell passes it on; Hydra's grammar wants both quoted."""
    key, sep, value = override.partition("=")
    if sep and any(c in value for c in "(= ") and value[:1] not in "'\"":
        return f"{key}='{value}'"
    return override


def _check_group_choices(overrides):
    for override in overrides:
        if "=" not in override:
            raise UserError(f"override {override!r} is not key=value (for example seed=3)")
        key, _, value = override.partition("=")
        key = key.lstrip("+~")
        if key in ("agent", "backbone", "variant") and value not in available(key):
            raise UserError(f"unknown {key} {value!r}: choose one of {', '.join(available(key))}")
        if key == "task" and value not in available("task"):
            tasks = available("task")
            close = difflib.get_close_matches(value, tasks, n=3)
            hint = f"did you mean {' or '.join(close)}? " if close else ""
            raise UserError(f"unknown task {value!r}: {hint}a task is <suite>/<name>, every task of dm_control's suite, "
                            f"Meta-World v3 and Adroit by its name (suites: {', '.join(sorted(TASKS))})")


MOVED = {f"kemertas.{name}": f"extras.{name}" for name in ("ir_weight", "ir_max", "id_weight")}


def _explain_hydra(error, overrides):
    wrong = _wrong_type(error.__cause__)
    if wrong:
        return wrong
    for override in overrides:
        key = override.partition("=")[0].lstrip("+~")
        if key in MOVED:
            return (f"{key} is now {MOVED[key]} (Kemertas et al.'s intrinsic reward and inverse dynamics serve srl and "
                    f"dbc too): pass {MOVED[key]}={override.partition('=')[2]}")
        if key not in ("agent", "task", "backbone", "variant") and not _is_config_key(key):
            return f"unknown config key {key!r}: the keys are listed in docs/config-keys.md (srl keys)"
    return f"the configuration does not compose: {str(error).strip().splitlines()[0]}"


def _check_switches(overrides):
    """``sac.burst=2`` as one sentence: OmegaConf reads any integer as a bool (2 is true), so a number given for a
    switch would pass silently as a value nobody meant."""
    for override in OverridesParser.create().parse_overrides(overrides=overrides):
        key = override.key_or_group
        if override.is_delete() or override.is_sweep_override() or not _is_config_key(key):
            continue
        meta = _metadata(key)
        value = override.value()
        if meta.ref_type is bool and not isinstance(value, bool) and not (value is None and meta.optional):
            raise UserError(f"{key} takes {TYPE_WORDS[bool]}, not {override.get_value_element_as_str()!r}")


def _metadata(key):
    """The schema's metadata of one config key (its type, whether null is allowed)."""
    parent, _, name = key.rpartition(".")
    node = _structured(schema())
    return (OmegaConf.select(node, parent) if parent else node)._get_node(name)._metadata


def _is_config_key(dotted):
    node = _structured(schema())
    for part in dotted.split("."):
        if not OmegaConf.is_config(node) or part not in node:
            return False
        node = node[part]
    return True


# What each type of the schema reads as on the command line.
TYPE_WORDS = {int: "an integer", float: "a number", bool: "true or false", str: "a string"}


def _wrong_type(error):
    """``num_train_frames=lots`` as one sentence naming the key and the type it takes (from the schema), or None
    when ``error`` is no value that failed its key's type."""
    key = getattr(error, "full_key", None)
    if not isinstance(error, ValidationError) or not key or not _is_config_key(key):
        return None
    meta = _metadata(key)
    words = TYPE_WORDS.get(meta.ref_type)
    if words is None:
        return None
    return f"{key} takes {words}{' or null' if meta.optional else ''}, not {error.value!r}"


def _explain_omegaconf(error):
    wrong = _wrong_type(error)
    if wrong:
        return wrong
    key = getattr(error, "full_key", None) or "a value"
    message = str(error).splitlines()[0]
    if "could not be converted" in message or "Invalid type" in message or "Value '" in message:
        return f"{key} has the wrong type: {message}"
    return f"{key}: {message}"
