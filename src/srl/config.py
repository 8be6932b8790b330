"""The typed configuration behind the Hydra YAML files, and its validation.

``load_config(["agent=srl", "task=dmc/walker_walk", "seed=3"])`` composes ``conf/config.yaml`` with the
``agent`` and ``task`` groups and the overrides, checks every value against :class:`Config`, and raises
:class:`~srl.errors.UserError` with one sentence for anything wrong, before a run directory exists.
"""

from dataclasses import dataclass, field
from typing import Optional
from importlib import resources
from pathlib import Path

from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from srl.errors import UserError
from srl.utils.schedule import parse_schedule


@dataclass
class AgentConfig:
    name: str = "drqv2"  # the registry key; the agent group file sets it


@dataclass
class BackboneConfig:
    name: str = "drqv2"  # drqv2 or sac; the backbone group file sets it


@dataclass
class SACConfig:
    """The SAC backbone's own keys (spec 5.5, Kemertas et al.'s gym defaults); conf/backbone/sac.yaml also sets
    lr 1e-3, hidden_dim 256, critic_target_tau 0.005, nstep 1 and update_every_steps 1, as they do."""

    init_temperature: float = 0.01
    alpha_lr: float = 1e-3
    alpha_beta: float = 0.9  # Adam's beta1 for the temperature (DBC's cluster runs: 0.5)
    actor_update_freq: int = 2  # updates between actor (and temperature) steps
    target_update_freq: int = 2  # updates between target EMAs
    encoder_tau: float = 0.005  # EMA rate of the target encoder (DBC: 0.05)
    burst: bool = True  # as many updates as seed steps when the seed phase ends
    # What the actor and target cadences count: env_steps, as DBC's and Kemertas et al.'s update(step) do (so their
    # burst, all at step init_steps, steps the actor every update), or updates.
    cadence: str = "env_steps"
    fresh_actor_latent: bool = True  # the actor reads the encoder after its steps (theirs); false: the critic's input
    # log pi of the action on the environment's scale: log pi(a / scale) - |A| log scale. Their pendulum acts in
    # torques of [-2, 2] (the gym/sparse_pendulum preset sets 2); 1 is the normalised action in [-1, 1].
    action_scale: float = 1.0
    # The tanh correction log(1 - tanh(u)^2): capped, their log(relu(1 - a^2) + 1e-6) (DBC's and Kemertas'
    # sac_ae-style actor, which stops at -13.8 per dimension for |u| > 7), or exact, 2 (log 2 - u - softplus(-2u)).
    log_det: str = "capped"


@dataclass
class SRLConfig:
    """SRL's weak-bisimulation objective (spec/algorithms.md 8.2; the ambiguity each switch resolves in 8.3)."""

    coef: float = 1.0  # weight of the encoder loss; Algorithm 1 has none, DBC/KEM use 0.5 (ambiguity 14)
    T: int = 2  # unrolled steps of the weak operator in the target (Table 3)
    mu_c: float = 0.5  # the margin's fixed mean (Table 3)
    # C_1 enters no loss: Assumption A.1 (E r <= C_1 before success) is what makes mu_c >= 2 C_1 >= |E r_i - E r_j|,
    # the condition of Theorems 4.4 and 4.5. Kept so a run records the assumption it was configured under.
    c1: float = 0.1
    latent: str = "trunk"  # trunk (critic's Linear-LN-tanh), pretanh (its LN output), head (own projection), encoder
    encoder_step: str = "summed"  # summed with the critic's (one backward), after or before it (srl/agents/objective.py)
    distance: str = "l2"  # l2 (appendix D.1), l1, huber_elementwise (DBC's per-dimension form, shared margins)
    target: str = "unrolled"  # unrolled (8.2), consecutive (alternative B), mean_margin (alternative C)
    eps_mode: str = "joint"  # joint (theta by the encoder loss), fixed (f = fixed_sigma), nll (f fit by Gaussian NLL)
    fixed_sigma: float = 0.1  # the margin's std when eps_mode=fixed
    model: str = "deterministic"  # deterministic (MSE, line 15) or probabilistic (Gaussian NLL; W2 in the target)
    model_hidden_dim: int = 512
    noise_hidden_dim: int = 256
    # At most this many rows of the batch have their next observation encoded to train the latent model: an
    # extra no-grad encoder pass on these rows only (0 = the whole batch: about +21% update time on pixels).
    model_batch_size: int = 64


@dataclass
class DBCConfig:
    """DBC's bisimulation objective (Zhang et al. 2021) on the DrQ-v2 backbone (spec 2.2 and ambiguity 27)."""

    coef: float = 0.5  # bisim_coef; the transition and reward losses have weight 1
    latent: str = "pretanh"  # DBC's embedding, LN(Linear(h)) with no tanh (deep_bisim4control encoder.py)
    encoder_step: str = "after"  # DBC's second encoder step, after the critic's (agent/bisim_agent.py, update)
    distance: str = "huber_elementwise"  # DBC's element-wise smooth-L1; l1 is the paper's form
    model: str = "probabilistic"  # DBC's local runs; deterministic is DBC's code default
    model_hidden_dim: int = 512
    model_batch_size: int = 0  # DBC encodes every next observation


@dataclass
class KemertasConfig:
    """Kemertas & Aumentado-Armstrong (2021)'s DBC variant (spec/algorithms.md 5); their defaults."""

    coef: float = 0.5  # bisim_coef
    c_r: float = 1.0  # weight of the reward distance in the target
    c_t: Optional[float] = None  # weight of the transition distance; null = the discount (DBC's gamma)
    latent: str = "pretanh"  # their encoder's output, DBC's (RobustBisimulation encoder.py): no tanh
    encoder_step: str = "after"  # their second encoder step (RobustBisimulation agent/bisim_agent.py, update)
    distance: str = "huber_elementwise"  # their 'huber' (DBC's element-wise form), l1 or l2
    model: str = "deterministic"  # their default transition model
    model_hidden_dim: int = 512
    model_batch_size: int = 0
    max_norm: bool = False  # true: project embeddings and predicted means onto the ball of c_R / (2 (1 - c_T))
    ir_weight: float = 0.0  # w_IR of the forward-model intrinsic reward (their gym presets: 2.0 cartpole, 0.1 pendulum)
    ir_max: float = 0.1  # its clip
    id_weight: float = 0.0  # weight of the inverse-dynamics regulariser (1.0 cartpole, 0.1 pendulum)


@dataclass
class DrMConfig:
    """DrM's dormant-ratio mechanism (Xu et al. 2024; spec/algorithms.md 4 and 7.2), DMC defaults."""

    dormant_threshold: float = 0.025  # a unit is dormant below this fraction of its layer's mean |output|
    target_dormant_ratio: float = 0.2  # beta*: the centre of the std and lambda sigmoids, the awakening bar
    dormant_temp: float = 10.0  # kappa of sigma(beta) = c / (1 + exp(-kappa (beta - beta*)))
    dormant_std_scale: float = 1.0  # c: DrM at HEAD (agents/drm.py, drm_mw.py, drm_adroit.py); its first commit had 0.8 on DMC
    target_lambda: float = 0.6  # lambda*: the most weight the expectile value gets in the critic target
    lambda_temp: float = 50.0  # kappa_lambda of lambda(beta) = lambda* / (1 + exp(kappa_lambda (beta - beta*)))
    lambda_mode: str = "dormant"  # dormant (DMC, Adroit: lambda(beta)) or constant (MetaWorld: lambda = lambda*)
    expectile: float = 0.9  # tau_e of the value's expectile regression (Adroit 0.7, door 0.6)
    perturb_interval: int = 100_000  # agent steps between perturbations
    perturb_rate: float = 2.0  # alpha = clip(1 - rate beta, min_perturb_factor, max_perturb_factor)
    min_perturb_factor: float = 0.2
    max_perturb_factor: float = 1.0  # per task in DrM: DMC 0.6-1.0, MetaWorld 0.95, Adroit 0.9
    awaken_after_seed: bool = True  # awakening only after the seed phase (DMC, Adroit; DrM's MetaWorld omits it)
    critic_head: str = "mlp"  # mlp (DrQ-v2's) or dropout_layernorm (DrM's MetaWorld Q heads)


@dataclass
class Config:
    # --- the run ---
    experiment: str = "default"  # first level of runs/<experiment>/<task>/<agent>/seed<k>/
    runs_dir: str = "runs"
    task_name: str = "dmc/walker_walk"  # set by the task group file, do not override by hand
    seed: int = 1
    device: str = "auto"  # auto (cuda if present), cpu, cuda, cuda:1, ...
    # --- environment ---
    obs: str = "pixels"  # pixels (uint8 3x84x84 frames) or states (the suite's low-dimensional state)
    frame_stack: int = 3
    action_repeat: int = 2
    image_size: int = 84
    max_episode_frames: int = 0  # 0 keeps the suite's episode length (DMC: 1000 frames, gym: 200)
    fast_render: bool = False  # smaller shadow map, persistent camera: about 1.7x faster, pixels differ by ~0.05/255
    msaa: bool = True  # False turns multisampling off: faster again, pixels differ on edges by ~0.7/255
    # The gym suite's sparse tasks (spec/algorithms.md 6.4, ambiguities 22-23); other suites refuse other values.
    sparsity: float = 1.0  # s in (0, 1]: reward limits scaled by s in the training env (1 = the default task)
    noise_dims: int = 1  # N_m: observations get (N_m - 1) x dim(S) fresh N(0, 1) dimensions (1 = none)
    eval_sparse: bool = False  # False evaluates on the default task, as [KEM] does; True on the sparse one
    # MetaWorld and Adroit: the camera ("" = the suite's: corner2, vil_camera) and the reward: dense (MetaWorld's
    # shaped v2 reward; Adroit's as DrM's wrapper gives it: the 1.4.2 sign error of hammer/door/relocate corrected,
    # rescaled by 1/50 pen, 1/100 hammer, 1/20 door, 1/30 relocate), sparse (MetaWorld:
    # the success flag; Adroit: the Sparse-v1 tasks, +10 on success else -0.1) or dense_raw (Adroit as shipped).
    camera: str = ""
    reward: str = "dense"
    # MetaWorld's object and goal positions: fresh, a new draw on every reset (DrM's metaworld_env.py,
    # _freeze_rand_vec = False), or mt1, one of MT1's 50 fixed configurations per reset.
    metaworld_goals: str = "fresh"
    # Adroit: fuse the 24-d hand joint positions into actor and critic as DrM does (ambiguity 20; the adroit
    # presets set it); false trains on pixels alone. Other suites have no proprioception to fuse.
    proprio: bool = False
    # --- training loop ---
    num_train_frames: int = 1_100_000
    num_seed_frames: int = 4000
    eval_every_frames: int = 10000
    num_eval_episodes: int = 10
    update_every_steps: int = 2
    # N environments in worker processes, stepped together; actions for all in one forward pass, and the
    # same updates per agent step as with one (N environments: N / update_every_steps updates an iteration).
    num_envs: int = 1
    # null (auto): a process per environment when num_envs > 1, and always for MetaWorld and Adroit (their GL
    # contexts collide, spec/envs.md 5); true: always; false: in the trainer's process (num_envs=1 only).
    env_processes: Optional[bool] = None
    # --- replay ---
    replay_buffer_size: int = 200_000  # Table 3 (DrQ-v2: 1e6)
    replay_device: str = "cpu"  # cpu, or same (the training device: keeps frames on the GPU)
    # The device data path: sampling without a host sync (a fixed candidate draw) and augmentation by one
    # gather. null (auto): on when the replay lives on a GPU; true runs the same code on the CPU (same batches).
    device_pipeline: Optional[bool] = None
    nstep: int = 3
    batch_size: int = 256
    discount: float = 0.99
    # --- DrQ-v2 backbone ---
    lr: float = 1e-4
    feature_dim: int = 50
    hidden_dim: int = 1024
    critic_target_tau: float = 0.01
    stddev_schedule: str = "linear(1.0,0.1,100000)"
    stddev_clip: float = 0.3
    precision: str = "fp32"  # fp32, or bf16 (autocast of the networks; losses stay fp32)
    channels_last: bool = True
    # torch.compile of the update (losses, backward, optimiser steps); cuda_graphs: replay it as CUDA graphs
    # (mode reduce-overhead) on a GPU; capturable: Adam's state and step count on the device (fused on CUDA).
    compile: bool = False
    cuda_graphs: bool = True
    capturable: bool = True
    # --- outputs ---
    save_video: bool = False
    use_tb: bool = True
    save_checkpoint: bool = True
    checkpoint_every_frames: int = 100_000
    agent: AgentConfig = field(default_factory=AgentConfig)
    backbone: BackboneConfig = field(default_factory=BackboneConfig)
    sac: SACConfig = field(default_factory=SACConfig)
    srl: SRLConfig = field(default_factory=SRLConfig)
    dbc: DBCConfig = field(default_factory=DBCConfig)
    drm: DrMConfig = field(default_factory=DrMConfig)
    kemertas: KemertasConfig = field(default_factory=KemertasConfig)


_CHOICES = {
    "obs": ("pixels", "states"),
    "precision": ("fp32", "bf16"),
    "metaworld_goals": ("fresh", "mt1"),
    "srl.latent": ("trunk", "pretanh", "head", "encoder"),
    "srl.encoder_step": ("summed", "after", "before"),
    "dbc.encoder_step": ("summed", "after", "before"),
    "kemertas.encoder_step": ("summed", "after", "before"),
    "sac.cadence": ("env_steps", "updates"),
    "sac.log_det": ("capped", "exact"),
    "srl.distance": ("l2", "l1", "huber_elementwise"),
    "srl.target": ("unrolled", "consecutive", "mean_margin"),
    "srl.eps_mode": ("joint", "fixed", "nll"),
    "srl.model": ("deterministic", "probabilistic"),
    "dbc.latent": ("trunk", "pretanh", "head", "encoder"),
    "dbc.distance": ("l2", "l1", "huber_elementwise"),
    "dbc.model": ("deterministic", "probabilistic"),
    "drm.lambda_mode": ("dormant", "constant"),
    "kemertas.latent": ("trunk", "pretanh", "head", "encoder"),
    "kemertas.distance": ("l2", "l1", "huber_elementwise"),
    "kemertas.model": ("deterministic", "probabilistic"),
    "drm.critic_head": ("mlp", "dropout_layernorm"),
}


def conf_dir():
    return Path(str(resources.files("srl") / "conf"))


def available(group):
    """Names of the options of a config group, e.g. ``available("task")`` -> ['dmc/acrobot_swingup', ...]."""
    root = conf_dir() / group
    return sorted(str(p.relative_to(root).with_suffix("")) for p in root.rglob("*.yaml"))


def load_config(overrides=()):
    overrides = [_quote_call(override) for override in overrides]
    _check_group_choices(overrides)
    GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module="srl.conf", version_base="1.3"):
            composed = compose(config_name="config", overrides=overrides)
    except HydraException as error:
        raise UserError(_explain_hydra(error, overrides)) from None
    finally:
        GlobalHydra.instance().clear()
    try:
        cfg = OmegaConf.merge(OmegaConf.structured(Config), composed)
    except OmegaConfBaseException as error:
        raise UserError(_explain_omegaconf(error)) from None
    validate(cfg)
    OmegaConf.set_readonly(cfg, True)
    return cfg


def validate(cfg):
    """Refuse values that would fail later, or silently train something other than what was asked."""
    for key, choices in _CHOICES.items():
        value = OmegaConf.select(cfg, key)
        if value not in choices:
            raise UserError(f"{key}={value} is not one of {', '.join(choices)}")
    positive = ("frame_stack", "action_repeat", "image_size", "num_train_frames", "eval_every_frames",
                "update_every_steps", "replay_buffer_size", "nstep", "batch_size", "feature_dim",
                "hidden_dim", "checkpoint_every_frames", "num_envs")
    for key in positive:
        if cfg[key] < 1:
            raise UserError(f"{key}={cfg[key]} must be at least 1")
    for key in ("num_seed_frames", "num_eval_episodes", "max_episode_frames"):
        if cfg[key] < 0:
            raise UserError(f"{key}={cfg[key]} must be zero or more")
    if not 0.0 <= cfg.discount <= 1.0:
        raise UserError(f"discount={cfg.discount} must lie in [0, 1]")
    if not 0.0 < cfg.critic_target_tau <= 1.0:
        raise UserError(f"critic_target_tau={cfg.critic_target_tau} must lie in (0, 1]")
    if cfg.lr <= 0:
        raise UserError(f"lr={cfg.lr} must be positive")
    if cfg.stddev_clip < 0:
        raise UserError(f"stddev_clip={cfg.stddev_clip} must be zero or more")
    if 0 < cfg.max_episode_frames < cfg.action_repeat:
        raise UserError(f"max_episode_frames={cfg.max_episode_frames} is shorter than one agent step "
                        f"(action_repeat={cfg.action_repeat})")
    if cfg.replay_device not in ("cpu", "same"):
        raise UserError(f"replay_device={cfg.replay_device} must be cpu or same")
    if cfg.num_envs > 1 and cfg.env_processes is False:
        raise UserError(f"num_envs={cfg.num_envs} steps its environments in worker processes: drop "
                        "env_processes=false")
    if cfg.device != "auto" and not (cfg.device == "cpu" or cfg.device.startswith("cuda")):
        raise UserError(f"device={cfg.device} must be auto, cpu, cuda or cuda:<index>")
    lookahead = max(cfg.nstep, cfg.srl.T if cfg.agent.name == "srl" else 1)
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
    if cfg.compile and cfg.agent.name == "drm":
        raise UserError("compile=true covers the DrQ-v2 backbone and its objectives, not DrM's host-side hooks "
                        "(dormant ratios, resets): pass compile=false with agent=drm")
    _validate_gym(cfg)
    _validate_robotics(cfg)
    _validate_objectives(cfg)


def _validate_gym(cfg):
    if not 0.0 < cfg.sparsity <= 1.0:
        raise UserError(f"sparsity={cfg.sparsity} must lie in (0, 1] (1 is the default, non-sparse task)")
    if cfg.noise_dims < 1:
        raise UserError(f"noise_dims={cfg.noise_dims} must be at least 1 (1 adds no distractor dimensions)")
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
    if cfg.reward not in ("dense", "sparse", "dense_raw"):
        raise UserError(f"reward={cfg.reward} is not one of dense, sparse, dense_raw")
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


def _validate_objectives(cfg):
    if cfg.srl.T < 1:
        raise UserError(f"srl.T={cfg.srl.T} must be at least 1 (the number of unrolled weak-operator steps)")
    for key in ("srl.coef", "srl.mu_c", "srl.c1", "srl.fixed_sigma", "dbc.coef"):
        if OmegaConf.select(cfg, key) < 0:
            raise UserError(f"{key}={OmegaConf.select(cfg, key)} must be zero or more")
    for key in ("srl.model_hidden_dim", "srl.noise_hidden_dim", "dbc.model_hidden_dim"):
        if OmegaConf.select(cfg, key) < 1:
            raise UserError(f"{key}={OmegaConf.select(cfg, key)} must be at least 1")
    for key in ("drm.expectile", "drm.dormant_threshold", "drm.dormant_std_scale", "drm.target_dormant_ratio",
                "drm.target_lambda",
                "drm.min_perturb_factor", "drm.max_perturb_factor"):
        if not 0 <= OmegaConf.select(cfg, key) <= 1:
            raise UserError(f"{key}={OmegaConf.select(cfg, key)} must lie in [0, 1]")
    if cfg.drm.min_perturb_factor > cfg.drm.max_perturb_factor:
        raise UserError(f"drm.min_perturb_factor={cfg.drm.min_perturb_factor} exceeds drm.max_perturb_factor="
                        f"{cfg.drm.max_perturb_factor}: lower the first or raise the second")
    for key in ("kemertas.coef", "kemertas.c_r", "kemertas.ir_weight", "kemertas.ir_max", "kemertas.id_weight"):
        if OmegaConf.select(cfg, key) < 0:
            raise UserError(f"{key}={OmegaConf.select(cfg, key)} must be zero or more")
    c_t = cfg.discount if cfg.kemertas.c_t is None else cfg.kemertas.c_t
    if not 0 <= c_t < 1:
        raise UserError(f"kemertas.c_t={c_t} must lie in [0, 1) (the ball's radius is c_R / (2 (1 - c_T)))")
    if cfg.backbone.name == "sac":
        if cfg.agent.name == "drm":
            raise UserError("agent=drm is a mechanism of the DrQ-v2 backbone: drop backbone=sac")
        if cfg.proprio:
            raise UserError("the SAC backbone fuses no proprioception: pass proprio=false with backbone=sac")
    for key in ("sac.actor_update_freq", "sac.target_update_freq"):
        if OmegaConf.select(cfg, key) < 1:
            raise UserError(f"{key}={OmegaConf.select(cfg, key)} must be at least 1")
    if cfg.sac.init_temperature <= 0 or not 0 < cfg.sac.encoder_tau <= 1:
        raise UserError("sac.init_temperature must be positive and sac.encoder_tau in (0, 1]")
    if cfg.sac.action_scale <= 0:
        raise UserError(f"sac.action_scale={cfg.sac.action_scale} must be positive")
    _validate_kemertas_norm(cfg, c_t)
    if cfg.drm.perturb_interval < 1:
        raise UserError(f"drm.perturb_interval={cfg.drm.perturb_interval} must be at least 1 agent step")
    for key in ("srl.model_batch_size", "dbc.model_batch_size"):
        if OmegaConf.select(cfg, key) < 0:
            raise UserError(f"{key}={OmegaConf.select(cfg, key)} must be zero (the whole batch) or more")


def _validate_kemertas_norm(cfg, c_t):
    """Their norm constraint must be able to bind: a tanh trunk's latent has a norm of at most sqrt(feature_dim)."""
    kem = cfg.kemertas
    if cfg.agent.name != "kemertas" or not kem.max_norm or cfg.backbone.name != "drqv2":
        return
    radius = 0.5 * kem.c_r / (1.0 - c_t)
    reach = cfg.feature_dim ** 0.5
    if kem.latent in ("trunk", "head") and radius >= reach:
        raise UserError(f"kemertas.max_norm=true projects onto a ball of radius {radius:g}, which the tanh latent "
                        f"kemertas.latent={kem.latent} (norm at most sqrt(feature_dim) = {reach:.2f}) never leaves: "
                        "use kemertas.latent=pretanh (the default) or encoder, or kemertas.max_norm=false")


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
        if key in ("agent", "task", "backbone") and value not in available(key):
            suites = sorted({t.split("/")[0] for t in available("task")})
            hint = f" (suites: {', '.join(suites)})" if key == "task" else ""
            raise UserError(f"unknown {key} {value!r}: choose one of {', '.join(available(key))}{hint}")


def _explain_hydra(error, overrides):
    for override in overrides:
        key = override.partition("=")[0].lstrip("+~")
        if key not in ("agent", "task") and not _is_config_key(key):
            return f"unknown config key {key!r}: the keys are listed in the README under 'Config keys'"
    return f"the configuration does not compose: {str(error).strip().splitlines()[0]}"


def _is_config_key(dotted):
    node = OmegaConf.structured(Config)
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
