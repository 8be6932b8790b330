"""Environment suites behind one factory: ``make_env(cfg, seed)``."""

from srl.envs.base import FrameStack
from srl.envs.gl import ensure_gl_backend
from srl.errors import UserError

ensure_gl_backend()

SUITES = {"dmc": ("srl.envs.dmc", "dmc", "pip install -e '.[dmc]'")}


def make_env(cfg, seed):
    """Build the environment of ``cfg.task_name`` (``suite/name``) with the config's render settings."""
    suite, _, name = cfg.task_name.partition("/")
    module = _import_suite(suite)
    if suite == "dmc":
        if not module.is_known(name):
            raise UserError(f"dm_control has no task {name!r}")
        try:
            return module.DMCEnv(name, seed, obs=cfg.obs, action_repeat=cfg.action_repeat,
                                 image_size=cfg.image_size, max_episode_frames=cfg.max_episode_frames,
                                 fast_render=cfg.fast_render, msaa=cfg.msaa)
        except ValueError as error:
            raise UserError(str(error)) from None
    raise UserError(f"unknown suite {suite!r}: choose one of {', '.join(SUITES)}")


def _import_suite(suite):
    import importlib

    if suite not in SUITES:
        raise UserError(f"unknown suite {suite!r}: choose one of {', '.join(SUITES)}")
    module_name, extra, install = SUITES[suite]
    try:
        return importlib.import_module(module_name)
    except ImportError as error:
        raise UserError(f"the {suite} suite is not installed ({error.name} is missing): run {install}") from None


__all__ = ["FrameStack", "make_env", "SUITES"]
