"""The training loop of Algorithm 1 (DrQ-v2's ``Workspace``): act, store, update every few steps, evaluate.

Counts: ``frame`` = simulator steps (after action repeat), ``step`` = agent decisions, ``update`` = gradient
steps. Evaluation and checkpoints happen at episode boundaries, once the frame count has passed their
next multiple, so a checkpoint never has to capture a simulator mid-episode and a resumed run replays
exactly what an uninterrupted one would have done.
"""

import math
import os
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf
from tqdm import tqdm

from srl.agents import make_agent, methods
from srl.agents.backbones.sac import SACConfig
from srl.config import schema
from srl.data.replay import ReplayBuffer
from srl.envs import FrameStack, make_env, proprio_dim
from srl.envs.vector import EnvGroup, env_seed
from srl.errors import NonFiniteLoss, UserError
from srl.train import checkpoint, seeding
from srl.train.logger import Logger
from srl.train.runinfo import write_run_info

EVAL_SEED_OFFSET = 10_000  # evaluation episodes start from other initial states than training ones
# Keys that may change between a run and its resumption without making it another run.
RESUMABLE_KEYS = {"num_train_frames", "device", "replay_device", "save_video", "use_tb", "save_checkpoint",
                  "checkpoint_every_frames", "runs_dir", "num_eval_episodes", "eval_every_frames",
                  "compile", "cuda_graphs", "capturable", "device_pipeline", "env_processes"}
# Keys added after runs were made with the behaviour they now switch: a run whose config lacks one had this
# value, not today's default (relaunching it with today's default is another run, and is refused as one).
ABSENT_MEANS = {"metaworld_goals": "mt1",
                **{f"sac.{key}": value for key, value in SACConfig.ABSENT_MEANS.items()},
                **{f"{m.name}.{key}": value for m in methods().values() for key, value in m.absent_means.items()}}


def _flat(tree, prefix=""):
    """{"srl": {"T": 2}} -> {"srl.T": 2}"""
    flat = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(_flat(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def run_directory(cfg):
    """runs/<experiment>/<task>/<agent>/seed<k>, the agent as ``<agent>_sac`` on the SAC backbone."""
    agent = cfg.agent.name if cfg.backbone.name == "drqv2" else f"{cfg.agent.name}_{cfg.backbone.name}"
    return Path(cfg.runs_dir) / cfg.experiment / cfg.task_name / agent / f"seed{cfg.seed}"


def resolve_device(name):
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise UserError(f"device={name} was asked for but torch sees no CUDA device: use device=cpu or auto")
    return torch.device(name)


class Trainer:
    def __init__(self, cfg, quiet=False):
        self.cfg = cfg
        self.quiet = quiet
        self.run_dir = run_directory(cfg)
        self.checkpoint_path = self.run_dir / "checkpoint.pt"
        self.device = resolve_device(cfg.device)
        self.action_repeat = cfg.action_repeat

    # --- set-up ---
    def _check_run_dir(self):
        """Refuse to resume a directory that holds a different run (before anything is written)."""
        config_path = self.run_dir / "config.yaml"
        resolved = OmegaConf.to_container(self.cfg, resolve=True)
        if config_path.exists():
            previous = _flat(OmegaConf.to_container(OmegaConf.load(config_path), resolve=True))
            resolved = _flat(resolved)
            # A key the run's config lacks was added by a later version of srl: the run had its default.
            absent = {k: v for k, v in ABSENT_MEANS.items()
                      if k != "metaworld_goals" or self.cfg.task_name.startswith("metaworld/")}
            defaults = {**_flat(OmegaConf.to_container(OmegaConf.structured(schema()))), **absent}
            if self.cfg.task_name.startswith("adroit/") and "proprio" not in previous:
                raise UserError(f"{self.run_dir} holds an Adroit run from an earlier srl, whose dense reward was "
                                "not yet on DrM's scale: pass experiment=<new name> for a new run")
            # Another method's section (srl.*, dbc.*, drm.*) does not change this run.
            sections = {m.name for m in methods().values() if m.section is not None}
            ignored = RESUMABLE_KEYS | (sections - {self.cfg.agent.name}) | (
                {"sac"} if self.cfg.backbone.name != "sac" else set())
            changed = [k for k in sorted(set(previous) | set(resolved)) if k.split(".")[0] not in ignored
                       and previous.get(k, defaults.get(k)) != resolved.get(k)]
            if changed:
                key = changed[0]
                raise UserError(f"{self.run_dir} already holds a run with other settings ({key}: "
                                f"{previous.get(key, defaults.get(key))} -> {resolved.get(key)}): pass "
                                "experiment=<new name> for a separate run, or move that directory away")

    def _build(self):
        cfg = self.cfg
        seeding.seed_everything(cfg.seed)
        process = True if cfg.num_envs > 1 else None
        envs = []
        try:
            for index in range(cfg.num_envs):
                envs.append(make_env(cfg, env_seed(cfg.seed, index), process=process))
            self.eval_env = make_env(cfg, cfg.seed + EVAL_SEED_OFFSET, evaluation=True)
        except BaseException:
            for env in envs:  # no worker outlives a failed start
                env.close()
            raise
        self.train_envs = EnvGroup(envs)
        try:
            self._build_learner()
        except BaseException:
            self.train_envs.close()
            self.eval_env.close()
            raise

    def _build_learner(self):
        cfg = self.cfg
        space = self.train_envs.observation_space
        obs_dtype = torch.uint8 if space.dtype == np.uint8 else torch.float32
        obs_shape = (space.shape[0] * cfg.frame_stack, *space.shape[1:])
        self.action_dim = self.train_envs.action_space.shape[0]
        self.proprio_dim = proprio_dim(cfg)
        self.agent = make_agent(cfg, obs_shape, obs_dtype, self.action_dim, self.device, self.proprio_dim)
        buffer_device = self.device if cfg.replay_device == "same" else torch.device("cpu")
        self.buffer = ReplayBuffer(cfg.replay_buffer_size, space.shape, obs_dtype, self.action_dim,
                                   frame_stack=cfg.frame_stack, nstep=cfg.nstep, discount=cfg.discount,
                                   device=buffer_device, seed=cfg.seed, proprio_dim=self.proprio_dim,
                                   num_lanes=cfg.num_envs, sync_free=device_pipeline(cfg, buffer_device))
        self.action_rng = np.random.default_rng(cfg.seed)
        self.step = 0
        self.episode = 0
        self.next_eval_frame = 0
        self.next_checkpoint_frame = cfg.checkpoint_every_frames
        self.last_eval_frame = None
        self.last_checkpoint_frame = None
        self.total_time = 0.0

    @property
    def frame(self):
        return self.step * self.action_repeat

    # --- the loop ---
    def run(self):
        """Train (or resume) until ``num_train_frames``; return the run directory."""
        self._check_run_dir()
        self._build()  # environments first: a missing suite or GL backend fails before any file is written
        try:
            return self._run()
        finally:  # whatever stops the run, no environment worker outlives it
            self.train_envs.close()
            self.eval_env.close()

    def _run(self):
        cfg = self.cfg
        self.run_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(self.cfg, self.run_dir / "config.yaml")
        state = checkpoint.load(self.checkpoint_path) if self.checkpoint_path.exists() else None
        if state is not None:
            self._restore(state)
        episode_length = (cfg.max_episode_frames or 1000) // cfg.action_repeat
        write_run_info(self.run_dir, {"device": str(self.device), "render": {
            "fast_render": cfg.fast_render, "msaa": cfg.msaa, "gl": _gl_backend()},
            "resumed_from_frame": self.frame if state is not None else None, "num_envs": cfg.num_envs,
            "device_pipeline": self.buffer.sync_free})
        # Rows and events past the checkpoint (or all of them, without one) belong to lost work: drop them.
        self.logger = Logger(self.run_dir, cfg.use_tb, resume_frame=self.frame)
        self.logger.restore(state["logger"] if state is not None else {"train_rows": 0, "eval_rows": 0})
        self._say(f"run directory {self.run_dir}" + (f", resumed at frame {self.frame}" if state else ""))
        self._say(f"replay buffer: {self.buffer.bytes_per_transition(episode_length):,.0f} bytes per transition "
                  f"on {self.buffer.device} (capacity {self.buffer.capacity:,})")
        train_steps = cfg.num_train_frames // self.action_repeat
        seed_steps = cfg.num_seed_frames // self.action_repeat
        self._start = time.perf_counter()
        self._postfix = {}  # the latest training and evaluation figures, shown together
        self._bar = tqdm(total=cfg.num_train_frames, initial=self.frame, unit="frame", dynamic_ncols=True,
                         disable=self.quiet, mininterval=1.0)
        finished_before = state is not None and self.step >= train_steps and self.last_eval_frame == self.frame
        try:
            if finished_before:
                self._say(f"the run is already complete at frame {self.frame}: raise num_train_frames to extend it")
                return self.run_dir
            if self.frame >= self.next_eval_frame:
                self._evaluate()
            while self.step < train_steps:
                if not self._train_round(train_steps, seed_steps):
                    break  # the frame budget ended mid-episode
                if self.frame >= self.next_eval_frame:
                    self._evaluate()
                if cfg.save_checkpoint and self.frame >= self.next_checkpoint_frame:
                    self._save()
            if self.last_eval_frame != self.frame:
                self._evaluate()
            if cfg.save_checkpoint:
                self._save()
        finally:
            self._bar.close()
            self.logger.close()
        return self.run_dir

    def _train_round(self, train_steps, seed_steps):
        """One episode on every training environment, stepped together; one that ends first waits for the
        others, so that a checkpoint finds every simulator between episodes. Returns False if the frame
        budget ended it mid-episode. With one environment a round is an episode, as in DrQ-v2."""
        cfg = self.cfg
        envs, buffer, agent = self.train_envs, self.buffer, self.agent
        clock = dict.fromkeys(("env", "act", "update"), 0.0)
        started = time.perf_counter()
        resets = envs.reset(range(len(envs)))
        clock["env"] += time.perf_counter() - started
        stacks = [FrameStack(cfg.frame_stack) for _ in resets]
        stacked = [stack.reset(obs) for stack, (obs, _) in zip(stacks, resets)]
        proprio = [self._proprio(info) for _, info in resets]
        for lane, (obs, _) in enumerate(resets):
            buffer.add_first(obs, proprio[lane], lane=lane)
        sums, counts = {}, {}  # per key: a metric may come from some updates only (DrM's perturbation)
        episodes = [dict(reward=0.0, bonus=0.0, steps=0, started=started) for _ in resets]
        running, finished = list(range(len(envs))), []
        while running and self.step < train_steps:
            running = running[:train_steps - self.step]  # the budget may end before every env steps
            tick = time.perf_counter()
            actions = [None] * len(running)
            if self.step + len(running) > seed_steps:  # one forward pass for every env past the seed phase
                policy = agent.act(np.stack([stacked[lane] for lane in running]), self.step, eval_mode=False,
                                   proprio=None if self.proprio_dim == 0 else np.stack([proprio[i] for i in running]),
                                   batched=True)
                if not np.isfinite(policy).all():  # NaN weights: the simulator would fail next, less clearly
                    self._stop_non_finite("the policy's action", policy)
            for k in range(len(running)):
                if self.step + k < seed_steps:
                    actions[k] = self.action_rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32)
                else:
                    actions[k] = policy[k]
            clock["act"] += time.perf_counter() - tick
            tick = time.perf_counter()
            updates_by = []  # updates made once step self.step + k had its own
            for k in range(len(running)):  # the updates of every step this iteration makes, in step order
                for _ in range(agent.updates_at(self.step + k, seed_steps, cfg.update_every_steps)):
                    batch = buffer.sample(cfg.batch_size, window=agent.window, window_obs=agent.window_obs)
                    metrics = agent.update(batch, self.step + k)
                    for key, value in metrics.items():
                        sums[key] = sums[key] + value if key in sums else value
                        counts[key] = counts.get(key, 0) + 1
                updates_by.append(agent.num_updates)
            clock["update"] += time.perf_counter() - tick
            tick = time.perf_counter()
            results = envs.step(running, actions)
            clock["env"] += time.perf_counter() - tick
            still_running = []
            for k, (lane, (obs, reward, terminated, truncated, info)) in enumerate(zip(running, results)):
                proprio[lane] = self._proprio(info)
                next_stacked = stacks[lane].push(obs)
                # An objective's intrinsic reward (Kemertas et al.) joins the stored reward, not the logged return.
                bonus = (agent.reward_bonus(stacked[lane], actions[k], next_stacked) if agent.gives_reward_bonus
                         else 0.0)
                buffer.add(actions[k], reward + bonus, obs, terminated, truncated, proprio[lane], lane=lane)
                stacked[lane] = next_stacked
                episode = episodes[lane]
                episode["reward"] += reward
                episode["bonus"] += bonus
                episode["steps"] += 1
                if terminated or truncated:
                    finished.append(dict(episode, frame=self.frame + (k + 1) * self.action_repeat,
                                         step=self.step + k + 1, update=updates_by[k],
                                         elapsed=time.perf_counter() - episode["started"]))
                else:
                    still_running.append(lane)
            self.step += len(running)
            running = still_running
        frames = sum(episode["steps"] for episode in episodes) * self.action_repeat
        self._bar.update(frames)
        elapsed = time.perf_counter() - started
        render = float(np.mean(envs.take_render_seconds()))  # the envs render in parallel: the mean is the wait
        timing = {"frames_per_hour": frames / max(elapsed, 1e-9) * 3600, "time_env": clock["env"],
                  "time_render": render, "time_act": clock["act"], "time_update": clock["update"]}
        averaged = {key: (value / counts[key]).item() for key, value in sums.items()}
        for episode in finished:
            self.episode += 1
            row = {"frame": episode["frame"], "step": episode["step"], "update": episode["update"],
                   "episode": self.episode, "episode_reward": episode["reward"],
                   "episode_length": episode["steps"] * self.action_repeat, "buffer_size": len(buffer),
                   "fps": episode["steps"] * self.action_repeat / max(episode["elapsed"], 1e-9),
                   "total_time": self._total_time(), **timing}
            if agent.gives_reward_bonus:
                row["episode_bonus"] = episode["bonus"]
            row.update(averaged)
            self.logger.log("train", row)
        if finished:
            last = finished[-1]
            self._postfix.update(fps=f"{frames / max(elapsed, 1e-9):.0f}",
                                 fph=f"{timing['frames_per_hour'] / 1e6:.2f}M", R=f"{last['reward']:.1f}")
            self._bar.set_postfix(self._postfix, refresh=False)
        bad = [key for key, value in averaged.items() if not math.isfinite(value)]
        if bad:
            self._stop_non_finite(bad[0], averaged[bad[0]])
        return len(finished) == len(envs)

    def _proprio(self, info):
        return info["proprio"] if self.proprio_dim else None

    def _stop_non_finite(self, what, value):
        kept = f"frame {self.last_checkpoint_frame}" if self.last_checkpoint_frame is not None else "none yet"
        raise NonFiniteLoss(f"{what} became {value} by frame {self.frame}; training stopped and the last "
                            f"checkpoint ({kept}) is intact: lower lr, or use precision=fp32, and relaunch")

    def _evaluate(self):
        cfg, env = self.cfg, self.eval_env
        rewards, lengths, frames = [], [], []
        successes = {}  # per episode: "success" (succeeded at any step), "goal_held" (the env's own criterion)
        started = time.perf_counter()
        for index in range(cfg.num_eval_episodes):
            obs, info = env.reset()
            proprio = self._proprio(info)
            stack = FrameStack(cfg.frame_stack)
            stacked = stack.reset(obs)
            record = cfg.save_video and index == 0
            if record:
                frames.append(env.render(256))
            total, steps, done, info, succeeded = 0.0, 0, False, {}, False
            while not done:
                action = self.agent.act(stacked, self.step, eval_mode=True, proprio=proprio)
                obs, reward, terminated, truncated, info = env.step(action)
                proprio = self._proprio(info)
                stacked = stack.push(obs)
                total += reward
                steps += 1
                succeeded = succeeded or bool(info.get("success", False))
                done = terminated or truncated
                if record:
                    frames.append(env.render(256))
            rewards.append(total)
            lengths.append(steps * self.action_repeat)
            for key, value in (("success", succeeded), ("goal_held", info.get("goal_held"))):
                if key in info:
                    successes.setdefault(key, []).append(float(bool(value)))
        if cfg.num_eval_episodes:
            row = {"frame": self.frame, "step": self.step, "update": self.agent.num_updates,
                   "episode": self.episode, "episode_reward": float(np.mean(rewards)),
                   "episode_length": float(np.mean(lengths)),
                   **{f"{key}_rate": float(np.mean(values)) for key, values in successes.items()},
                   "fps": sum(lengths) / max(time.perf_counter() - started, 1e-9), "total_time": self._total_time()}
            self.logger.log("eval", row)
            self._postfix["eval_R"] = f"{row['episode_reward']:.1f}"
            self._bar.set_postfix(self._postfix, refresh=False)
        if frames:
            self._save_video(frames)
        self.last_eval_frame = self.frame
        while self.next_eval_frame <= self.frame:
            self.next_eval_frame += cfg.eval_every_frames

    def _save_video(self, frames):
        import imageio

        folder = self.run_dir / "videos"
        folder.mkdir(exist_ok=True)
        imageio.mimsave(folder / f"eval_{self.frame}.gif", frames, duration=1000 / 20, loop=0)

    # --- checkpoints ---
    def _save(self):
        self.last_checkpoint_frame = self.frame
        while self.next_checkpoint_frame <= self.frame:
            self.next_checkpoint_frame += self.cfg.checkpoint_every_frames
        state = {
            "format": 1,
            "counters": {"step": self.step, "episode": self.episode, "next_eval_frame": self.next_eval_frame,
                         "next_checkpoint_frame": self.next_checkpoint_frame,
                         "last_eval_frame": -1 if self.last_eval_frame is None else self.last_eval_frame,
                         "total_time": self._total_time()},
            "agent": self.agent.state_dict(),
            "buffer": self.buffer.state_dict(),
            "rng": seeding.rng_state(),
            "action_rng": self.action_rng.bit_generator.state,
            "train_env_rng": self.train_envs.get_rng_state(),
            "eval_env_rng": self.eval_env.get_rng_state(),
            "logger": self.logger.state(),
        }
        checkpoint.save(state, self.checkpoint_path)

    def _restore(self, state):
        if state.get("format") != 1:
            raise UserError(f"{self.checkpoint_path} was written by another version of srl: start a new experiment")
        counters = state["counters"]
        self.step, self.episode = int(counters["step"]), int(counters["episode"])
        self.next_eval_frame = int(counters["next_eval_frame"])
        self.next_checkpoint_frame = int(counters["next_checkpoint_frame"])
        self.last_eval_frame = None if counters["last_eval_frame"] < 0 else int(counters["last_eval_frame"])
        self.last_checkpoint_frame = self.frame
        self.total_time = float(counters["total_time"])
        try:
            self.agent.load_state_dict(state["agent"])
        except (KeyError, RuntimeError, ValueError) as error:
            raise UserError(f"{self.checkpoint_path} does not match this agent's networks "
                            f"({type(error).__name__}): use a new experiment name") from None
        self.buffer.load_state_dict(state["buffer"])
        seeding.set_rng_state(state["rng"])
        self.action_rng.bit_generator.state = state["action_rng"]
        states = state["train_env_rng"]
        self.train_envs.set_rng_state(states if isinstance(states, list) else [states])  # a checkpoint from before num_envs
        self.eval_env.set_rng_state(state["eval_env_rng"])

    # --- helpers ---
    def _total_time(self):
        return self.total_time + time.perf_counter() - self._start

    def _say(self, message):
        if not self.quiet:
            tqdm.write(message)


def device_pipeline(cfg, buffer_device):
    """Whether sampling and augmentation take the device path (no host sync): ``device_pipeline``, or by default
    whenever the replay lives off the CPU."""
    if cfg.device_pipeline is None:
        return buffer_device.type != "cpu"
    return bool(cfg.device_pipeline)


def _gl_backend():
    return os.environ.get("MUJOCO_GL", "unset")
