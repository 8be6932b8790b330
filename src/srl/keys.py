"""The run's keys and the full schema: every key that is not a method's, with its default, help and bounds, and
the schema that adds a section per registered method (:func:`schema`), whose reference ``srl keys`` prints.

Each method's keys live in its own file (``SRLConfig`` in ``agents/objectives/srl.py``, ...); this file holds the
rest, so that a key has one home. Composing and checking a run's configuration is ``srl/config.py``'s job.
"""

from dataclasses import dataclass, make_dataclass
from typing import Optional

from srl.agents.backbones.sac import SACConfig
from srl.agents.objectives.extras import ExtrasConfig
from srl.agents.registry import methods
from srl.schema import key, reference, section


@dataclass
class AgentConfig:
    name: str = key("drqv2", "the method: agent=<name> picks its registered record (srl/agents/registry.py) and the run keys its preset sets")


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
    noise_dims: int = key(1, "gym and dmc states: N_m; observations get (N_m - 1) x dim(S) fresh distractor "
                          "dimensions (1 = none)", least=1)
    noise_scale: float = key(1.0, "standard deviation of the distractor dimensions", above=0)
    noise_kind: str = key("iid", "distractor dimensions: iid (fresh N(0, scale^2) every simulator step) or ar1 "
                          "(each dimension an AR(1) path with that marginal, restarted at every reset)",
                          choices=("iid", "ar1"))
    noise_correlation: float = key(0.0, "noise_kind=ar1: rho in (0, 1), the correlation of consecutive simulator "
                                   "steps", least=0, most=1)
    background: str = key("none", "dmc pixels: what replaces the floor and the sky: none, shapes (moving coloured "
                          "shapes), noise (fresh RGB noise every frame), video (the images and videos of "
                          "background_dir)", choices=("none", "shapes", "noise", "video"))
    background_dir: str = key("", "background=video: a folder of images or videos that imageio reads")
    eval_background: str = key("", "the evaluation env's background ('' = background's kind, another draw)",
                               choices=("", "none", "shapes", "noise", "video"))
    ood_eval: str = key("", "a second, out-of-distribution evaluation after each one, logged as ood_* columns of "
                        "eval.csv: distractor overrides, e.g. 'noise_scale=2 noise_kind=ar1 noise_correlation=0.9' "
                        "or 'eval_background=noise' ('' = none)")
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
    stddev_schedule: Optional[str] = key("linear(1.0,0.1,100000)", "DrQ-v2's exploration std in agent steps: a "
                                         "number, linear(init,final,steps) or step_linear(init,final1,steps1,"
                                         "final2,steps2); null on the SAC backbone, whose policy sets its own std")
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
    use_wandb: bool = key(False, "Weights & Biases: the TensorBoard curves and the config (the wandb extra; "
                          "docs/wandb.md)")
    wandb_project: str = key("srl", "use_wandb: the Weights & Biases project")
    save_checkpoint: bool = key(True, "keep checkpoint.pt (resumable runs)")
    checkpoint_every_frames: int = key(100_000, "frames between checkpoints", least=1)
    keep_weights_every_frames: int = key(0, "keep the agent's weights at the first evaluation past every multiple "
                                         "of this many frames, in weights/frame_<k>.pt, for srl probe "
                                         "--over-training (0 = none; weights only, not resumable)", least=0)
    agent: AgentConfig = section(AgentConfig, "the method")
    backbone: BackboneConfig = section(BackboneConfig, "the backbone")
    sac: SACConfig = section(SACConfig, "the SAC backbone's keys")
    extras: ExtrasConfig = section(ExtrasConfig, "Kemertas et al.'s intrinsic reward and inverse dynamics")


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
    if name == "Config":  # srl.keys.Config: the schema of the methods registered now
        return schema()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def keys_reference():
    """Every key of the schema as Markdown, the text of docs/config-keys.md (``srl keys``)."""
    sections = {"": ("The run", "Environment, training loop, replay and the DrQ-v2 backbone. Task presets (`task=`) "
                     "set frames and exploration; `agent=` and `backbone=` pick a method and a backbone."),
                "agent": ("`agent`", "Set by `agent=<name>`: " + ", ".join(f"`{n}`" for n in methods()) + "."),
                "backbone": ("`backbone`", "Set by `backbone=<name>`."),
                "sac": ("`sac.*`: the SAC backbone", "Read with `backbone=sac` only."),
                "extras": ("`extras.*`: Kemertas et al.'s intrinsic reward and inverse dynamics",
                           "Read by the objectives with a latent model (`srl`, `dbc`, `kemertas`); on by default for "
                           "`kemertas` only, where the task preset sets a weight ([Kemertas et al.]"
                           "(methods/kemertas.md#extras))."),
                }
    for m in methods().values():
        if m.section is not None:
            sections[m.name] = (f"`{m.name}.*`", f"Read with `agent={m.name}` only: {m.summary}.")
    header = ("# Config keys\n\nGenerated by `srl keys` from the typed schema (`srl/keys.py` and each method's "
              "section in its own file); edit the schema, not this page. Any key takes a command-line override, "
              "`key=value` or `section.key=value`; `null` means unset.\n\n")
    return header + reference(schema(), sections)
