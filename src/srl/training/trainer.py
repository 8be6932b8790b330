"""The training loop of Algorithm 1 (DrQ-v2's ``Workspace``): act, store, update every few steps, evaluate.

Counts: ``frame`` = simulator steps (after action repeat), ``step`` = agent decisions, ``update`` = gradient
steps. Evaluation and checkpoints happen at episode boundaries, once the frame count has passed their
next multiple, so a checkpoint never has to capture a simulator mid-episode and a resumed run replays
exactly what an uninterrupted one would have done.

The trainer is handed its parts (:mod:`srl.training.parts`: environments, agent, replay) or builds them; the run
directory's identity is :mod:`srl.training.rundir`'s, evaluation :mod:`srl.training.evaluate`'s, the checkpoint's
contents :mod:`srl.training.state`'s and the round's timers :mod:`srl.training.timing`'s.
"""

import math
import os
import sys
import time

import numpy as np
from omegaconf import OmegaConf
from tqdm.auto import tqdm  # a widget in a notebook, the terminal bar elsewhere

from srl.envs import FrameStack
from srl.errors import NonFiniteLoss
from srl.training import checkpoint
from srl.training.evaluate import evaluate, save_video
from srl.training.logger import Logger
from srl.training.parts import build_parts, device_pipeline, resolve_device
from srl.training.rundir import check_resumable, run_directory
from srl.training.runinfo import write_run_info
from srl.training.state import Progress, restore, snapshot
from srl.training.timing import Clock, Sums
from srl.utils.precision import bf16_warning

__all__ = ["Trainer", "device_pipeline", "resolve_device", "run_directory"]


class Trainer:
    def __init__(self, cfg, quiet=False, parts=None):
        self.cfg = cfg
        self.quiet = quiet
        self.run_dir = run_directory(cfg)
        self.checkpoint_path = self.run_dir / "checkpoint.pt"
        self.device = resolve_device(cfg.device)
        self.action_repeat = cfg.action_repeat
        self.parts = parts
        if parts is not None:
            self._adopt(parts)

    # --- set-up ---
    def _check_run_dir(self):
        """Refuse to resume a directory that holds a different run (before anything is written)."""
        check_resumable(self.cfg, self.run_dir)

    def _build(self):
        self._adopt(build_parts(self.cfg, self.device))

    def _adopt(self, parts):
        self.parts = parts
        self.train_envs, self.eval_env, self.agent, self.buffer = (parts.train_envs, parts.eval_env, parts.agent,
                                                                   parts.buffer)
        self.ood_env = parts.ood_env
        self.action_dim, self.proprio_dim = parts.action_dim, parts.proprio_dim
        self.action_rng = np.random.default_rng(self.cfg.seed)
        self.progress = Progress(next_checkpoint_frame=self.cfg.checkpoint_every_frames)

    # The loop's counters live in ``progress`` (what a checkpoint stores of them).
    @property
    def step(self):
        return self.progress.step

    @step.setter
    def step(self, value):
        self.progress.step = value

    @property
    def episode(self):
        return self.progress.episode

    @episode.setter
    def episode(self, value):
        self.progress.episode = value

    @property
    def frame(self):
        return self.step * self.action_repeat

    # --- the loop ---
    def run(self):
        """Train (or resume) until ``num_train_frames``; return the run directory."""
        self._check_run_dir()
        slow = bf16_warning(self.cfg.precision, self.device)
        if slow:  # said whatever ``quiet`` is: it costs a run most of its speed
            print(slow, file=sys.stderr)
        if self.parts is None:
            self._build()  # environments first: a missing suite or GL backend fails before any file is written
        try:
            return self._run()
        finally:  # whatever stops the run, no environment worker outlives it
            self.parts.close()

    def _run(self):
        cfg, progress = self.cfg, self.progress
        state = self._open_run_dir()
        train_steps = cfg.num_train_frames // self.action_repeat
        seed_steps = cfg.num_seed_frames // self.action_repeat
        self._start = time.perf_counter()
        self._postfix = {}  # the latest training and evaluation figures, shown together
        self._bar = tqdm(total=cfg.num_train_frames, initial=self.frame, unit="frame", dynamic_ncols=True,
                         disable=self.quiet, mininterval=1.0)
        try:
            if state is not None and self.step >= train_steps and progress.last_eval_frame == self.frame:
                self._say(f"the run is already complete at frame {self.frame}: raise num_train_frames to extend it")
                return self.run_dir
            if self.frame >= progress.next_eval_frame:
                self._evaluate()
            while self.step < train_steps:
                if not self._train_round(train_steps, seed_steps):
                    break  # the frame budget ended mid-episode
                if self.frame >= progress.next_eval_frame:
                    self._evaluate()
                if cfg.save_checkpoint and self.frame >= progress.next_checkpoint_frame:
                    self._save()
            if progress.last_eval_frame != self.frame:
                self._evaluate()
            if cfg.save_checkpoint:
                self._save()
        finally:
            self._bar.close()
            self.logger.close()
        return self.run_dir

    def _open_run_dir(self):
        """Write the config and run info, resume from the checkpoint if there is one, open the logs; returns the
        checkpoint's state (None for a new run)."""
        cfg = self.cfg
        self.run_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(cfg, self.run_dir / "config.yaml")
        state = checkpoint.load(self.checkpoint_path) if self.checkpoint_path.exists() else None
        if state is not None:
            self._restore(state)
        episode_length = (cfg.max_episode_frames or 1000) // cfg.action_repeat
        write_run_info(self.run_dir, {"device": str(self.device), "render": {
            "fast_render": cfg.fast_render, "msaa": cfg.msaa, "gl": os.environ.get("MUJOCO_GL", "unset")},
            "resumed_from_frame": self.frame if state is not None else None, "num_envs": cfg.num_envs,
            "device_pipeline": self.buffer.sync_free}, from_frame=self.frame if state is not None else None)
        wandb = None
        if cfg.use_wandb:  # grouped by all but the seed: <experiment>/<task>/<agent>
            wandb = {"project": cfg.wandb_project, "group": str(self.run_dir.parent.relative_to(cfg.runs_dir)),
                     "config": OmegaConf.to_container(cfg, resolve=True)}
        # Rows and events past the checkpoint (or all of them, without one) belong to lost work: drop them.
        self.logger = Logger(self.run_dir, cfg.use_tb, resume_frame=self.frame, wandb=wandb)
        self.logger.restore(state["logger"] if state is not None else {"train_rows": 0, "eval_rows": 0})
        self._say(f"run directory {self.run_dir}" + (f", resumed at frame {self.frame}" if state else ""))
        self._say(f"replay buffer: {self.buffer.bytes_per_transition(episode_length):,.0f} bytes per transition "
                  f"on {self.buffer.device} (capacity {self.buffer.capacity:,})")
        return state

    def _train_round(self, train_steps, seed_steps):
        """One episode on every training environment, stepped together; one that ends first waits for the
        others, so that a checkpoint finds every simulator between episodes. Returns False if the frame
        budget ended it mid-episode. With one environment a round is an episode, as in DrQ-v2."""
        cfg, envs, buffer = self.cfg, self.train_envs, self.buffer
        clock, sums = Clock(), Sums()
        with clock("env"):
            resets = envs.reset(range(len(envs)))
        stacks = [FrameStack(cfg.frame_stack) for _ in resets]
        stacked = [stack.reset(obs) for stack, (obs, _) in zip(stacks, resets)]
        proprio = [self._proprio(info) for _, info in resets]
        for lane, (obs, _) in enumerate(resets):
            buffer.add_first(obs, proprio[lane], lane=lane)
        episodes = [dict(reward=0.0, bonus=0.0, steps=0, started=clock.started) for _ in resets]
        running, finished = list(range(len(envs))), []
        while running and self.step < train_steps:
            running = running[:train_steps - self.step]  # the budget may end before every env steps
            with clock("act"):
                actions = self._act(running, stacked, proprio, seed_steps)
            with clock("update"):
                updates_by = self._update(len(running), seed_steps, sums)
            with clock("env"):
                results = envs.step(running, actions)
            still_running = []
            for k, (lane, (obs, reward, terminated, truncated, info)) in enumerate(zip(running, results)):
                proprio[lane] = self._proprio(info)
                next_stacked = stacks[lane].push(obs)
                # An objective's intrinsic reward (Kemertas et al.) joins the stored reward, not the logged return.
                bonus = (self.agent.reward_bonus(stacked[lane], actions[k], next_stacked)
                         if self.agent.gives_reward_bonus else 0.0)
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
        self._log_round(episodes, finished, clock, sums.means())
        return len(finished) == len(envs)

    def _act(self, running, stacked, proprio, seed_steps):
        """An action for each running env: uniform in the seed phase, else the policy's (one forward for all)."""
        if self.step + len(running) > seed_steps:
            policy = self.agent.act(np.stack([stacked[lane] for lane in running]), self.step, eval_mode=False,
                                    proprio=None if self.proprio_dim == 0 else np.stack([proprio[i] for i in running]),
                                    batched=True)
            if not np.isfinite(policy).all():  # NaN weights: the simulator would fail next, less clearly
                self._stop_non_finite("the policy's action", policy)
        return [self.action_rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32) if self.step + k < seed_steps
                else policy[k] for k in range(len(running))]

    def _update(self, num_steps, seed_steps, sums):
        """The updates of the next ``num_steps`` agent steps, in step order; returns the update count after each."""
        cfg, agent, updates_by = self.cfg, self.agent, []
        for k in range(num_steps):
            for _ in range(agent.updates_at(self.step + k, seed_steps, cfg.update_every_steps)):
                batch = self.buffer.sample(cfg.batch_size, window=agent.window, window_obs=agent.window_obs)
                sums.add(agent.update(batch, self.step + k))
            updates_by.append(agent.num_updates)
        return updates_by

    def _log_round(self, episodes, finished, clock, averaged):
        frames = sum(episode["steps"] for episode in episodes) * self.action_repeat
        self._bar.update(frames)
        elapsed = time.perf_counter() - clock.started
        render = float(np.mean(self.train_envs.take_render_seconds()))  # rendered in parallel: the mean is the wait
        timing = {"frames_per_hour": frames / max(elapsed, 1e-9) * 3600, "time_env": clock["env"],
                  "time_render": render, "time_act": clock["act"], "time_update": clock["update"]}
        for episode in finished:
            self.episode += 1
            row = {"frame": episode["frame"], "step": episode["step"], "update": episode["update"],
                   "episode": self.episode, "episode_reward": episode["reward"],
                   "episode_length": episode["steps"] * self.action_repeat, "buffer_size": len(self.buffer),
                   "fps": episode["steps"] * self.action_repeat / max(episode["elapsed"], 1e-9),
                   "total_time": self._total_time(), **timing}
            if self.agent.gives_reward_bonus:
                row["episode_bonus"] = episode["bonus"]
            row.update(averaged)
            self.logger.log("train", row)
        if finished:
            self._postfix.update(fps=f"{frames / max(elapsed, 1e-9):.0f}",
                                 fph=f"{timing['frames_per_hour'] / 1e6:.2f}M", R=f"{finished[-1]['reward']:.1f}")
            self._bar.set_postfix(self._postfix, refresh=False)
        bad = [key for key, value in averaged.items() if not math.isfinite(value)]
        if bad:
            self._stop_non_finite(bad[0], averaged[bad[0]])

    def _proprio(self, info):
        return info["proprio"] if self.proprio_dim else None

    def _stop_non_finite(self, what, value):
        last = self.progress.last_checkpoint_frame
        kept = f"frame {last}" if last is not None else "none yet"
        raise NonFiniteLoss(f"{what} became {value} by frame {self.frame}; training stopped and the last "
                            f"checkpoint ({kept}) is intact: lower lr, or use precision=fp32, and relaunch")

    def _evaluate(self):
        cfg, progress = self.cfg, self.progress
        figures, frames = evaluate(self.agent, self.eval_env, cfg, self.step, self._proprio, record=cfg.save_video)
        if figures is not None and self.ood_env is not None:
            ood, _ = evaluate(self.agent, self.ood_env, cfg, self.step, self._proprio)
            figures.update({f"ood_{key}": value for key, value in ood.items() if key != "fps"})
        if figures is not None:
            row = {"frame": self.frame, "step": self.step, "update": self.agent.num_updates, "episode": self.episode,
                   **figures, "total_time": self._total_time()}
            self.logger.log("eval", row)
            self._postfix["eval_R"] = f"{row['episode_reward']:.1f}"
            self._bar.set_postfix(self._postfix, refresh=False)
        if frames:
            save_video(self.run_dir, self.frame, frames)
        self._keep_weights()
        progress.last_eval_frame = self.frame
        while progress.next_eval_frame <= self.frame:
            progress.next_eval_frame += cfg.eval_every_frames

    # --- checkpoints ---
    def _save(self):
        progress = self.progress
        progress.last_checkpoint_frame = self.frame
        while progress.next_checkpoint_frame <= self.frame:
            progress.next_checkpoint_frame += self.cfg.checkpoint_every_frames
        checkpoint.save(snapshot(self, self._total_time()), self.checkpoint_path)

    def _keep_weights(self):
        """The agent's weights at the first evaluation at or past each multiple of keep_weights_every_frames (frame 0
        included: the untrained encoder is the probes' baseline); a resumed run finds what it kept by the names."""
        every = self.cfg.keep_weights_every_frames
        if not every:
            return
        folder = self.run_dir / "weights"
        kept = {int(p.stem.partition("_")[2]) // every for p in folder.glob("frame_*.pt")}
        if self.frame // every not in kept:
            folder.mkdir(exist_ok=True)
            checkpoint.save({"agent": self.agent.state_dict(), "frame": self.frame},
                            folder / f"frame_{self.frame:09d}.pt")

    def _restore(self, state):
        restore(self, state, self.checkpoint_path)

    # --- helpers ---
    def _total_time(self):
        return self.progress.total_time + time.perf_counter() - self._start

    def _say(self, message):
        if not self.quiet:
            tqdm.write(message)
