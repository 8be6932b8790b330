"""A replay buffer that stores each frame once and rebuilds everything else when it samples.

Storage is a ring of *entries*, as in DrQ-v2's episode files: entry ``g`` of an episode holds the
observation ``o_g`` and the action, reward and termination flag that *led to* it (the reset entry has a
zero action and reward). Per entry we keep its position ``t`` in its episode and whether it is the last
entry of a finished episode, which is all sampling needs:

* frame stack of entry ``g``: ``o_{g-k+1} .. o_g``, with the episode's first frame repeated before ``t = 0``;
* n-step return from start ``g``, with ``m = min(n, steps left in the episode)``:
  ``R = sum_{i<m} gamma^i r_{g+1+i}`` and bootstrap discount ``Gamma = gamma^m`` (0 if the episode
  terminated at ``g+m``; a truncated episode still bootstraps from its final observation);
* an optional window of the next ``T`` actions, rewards and stacked observations, with a mask that is 0
  past the episode end;
* with ``proprio_dim`` > 0, a proprioceptive vector per entry (Adroit's hand state), returned unstacked
  for the start and the n-step end, as DrM's Adroit buffer returns ``obs_sensor``.

Every start index with at least one transition after it is valid, the last n-1 of an episode included.
Candidates are drawn uniformly and invalid ones rejected, so the cost of a batch does not depend on how
many transitions are stored. The same code runs with the storage on the CPU or on a GPU.
"""

from dataclasses import dataclass, fields
from typing import Optional

import torch

from srl.errors import UserError


@dataclass
class Batch:
    obs: torch.Tensor  # (B, k*C, H, W) or (B, k*D): the stacked observation at the start
    action: torch.Tensor  # (B, A): the action taken there
    reward: torch.Tensor  # (B, 1): n-step discounted return
    discount: torch.Tensor  # (B, 1): bootstrap factor gamma^m, 0 after a termination
    next_obs: torch.Tensor  # stacked observation m steps later
    # Present when sampled with window=T > 0 (multi-step objectives: SRL's T-step target, DBC's 1-step model).
    window_obs: Optional[torch.Tensor] = None  # (B, T', k*C, H, W): stacked observations 1..T' <= T steps later
    window_action: Optional[torch.Tensor] = None  # (B, T, A): actions a_t .. a_{t+T-1}
    window_reward: Optional[torch.Tensor] = None  # (B, T): immediate rewards r_t .. r_{t+T-1} of (s_{t+k}, a_{t+k})
    window_mask: Optional[torch.Tensor] = None  # (B, T): 1 where step j lies inside the episode
    # Present when the buffer stores proprioception.
    proprio: Optional[torch.Tensor] = None  # (B, P) at the start
    next_proprio: Optional[torch.Tensor] = None  # (B, P) m steps later

    def to(self, device, non_blocking=True):
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        return Batch(**{k: None if v is None else v.to(device, non_blocking=non_blocking) for k, v in values.items()})


class ReplayBuffer:
    def __init__(self, capacity, obs_shape, obs_dtype, action_dim, frame_stack=3, nstep=3, discount=0.99,
                 device="cpu", seed=0, proprio_dim=0):
        self.capacity = int(capacity)
        self.frame_stack = frame_stack
        self.nstep = nstep
        self.discount = discount
        self.device = torch.device(device)
        self.obs = torch.empty((self.capacity, *obs_shape), dtype=obs_dtype, device=self.device)
        self.action = torch.zeros((self.capacity, action_dim), dtype=torch.float32, device=self.device)
        self.reward = torch.zeros(self.capacity, dtype=torch.float32, device=self.device)
        self.position = torch.zeros(self.capacity, dtype=torch.int32, device=self.device)  # t within episode
        self.last = torch.zeros(self.capacity, dtype=torch.bool, device=self.device)
        self.terminal = torch.zeros(self.capacity, dtype=torch.bool, device=self.device)
        self.proprio = (torch.zeros((self.capacity, proprio_dim), dtype=torch.float32, device=self.device)
                        if proprio_dim else None)
        self.num_written = 0  # entries written since the start; entry g lives in slot g % capacity
        self._episode_position = None  # t of the newest entry while an episode is open, else None
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(seed)
        self._arange_k = torch.arange(frame_stack - 1, -1, -1, device=self.device)  # k-1 .. 0 frames back

    # --- writing ---
    def add_first(self, obs, proprio=None):
        """Start an episode with its reset observation (an open episode is closed as truncated)."""
        self._check_proprio(proprio)
        if self._episode_position is not None:
            self.last[(self.num_written - 1) % self.capacity] = True
        self._write(obs, action=None, reward=0.0, position=0, last=False, terminal=False, proprio=proprio)
        self._episode_position = 0

    def add(self, action, reward, next_obs, terminated, truncated, proprio=None):
        """Append one transition of the open episode: the action taken, its reward, what it led to."""
        if self._episode_position is None:
            raise RuntimeError("ReplayBuffer.add called before add_first")
        self._check_proprio(proprio)
        done = bool(terminated or truncated)
        self._write(next_obs, action, reward, self._episode_position + 1, done, bool(terminated), proprio)
        self._episode_position = None if done else self._episode_position + 1

    def _check_proprio(self, proprio):
        # Before anything is written: a full ring would otherwise lose its oldest entry to a refused call.
        if self.proprio is not None and proprio is None:
            raise ValueError("this buffer stores proprioception: pass proprio= with every observation")
        if self.proprio is None and proprio is not None:
            raise ValueError("this buffer stores no proprioception: build it with proprio_dim > 0")

    def _write(self, obs, action, reward, position, last, terminal, proprio=None):
        slot = self.num_written % self.capacity
        self.obs[slot] = torch.as_tensor(obs)
        if self.proprio is not None:
            self.proprio[slot] = torch.as_tensor(proprio, dtype=torch.float32)
        if action is None:
            self.action[slot] = 0.0
        else:
            self.action[slot] = torch.as_tensor(action, dtype=torch.float32)
        self.reward[slot] = float(reward)
        self.position[slot] = position
        self.last[slot] = last
        self.terminal[slot] = terminal
        self.num_written += 1

    # --- reading ---
    def __len__(self):
        """Number of stored transitions (entries that end a transition)."""
        stored = min(self.num_written, self.capacity)
        return int((self.position[:stored] > 0).sum())

    def bytes_per_transition(self, episode_length=None):
        """Allocated bytes per stored entry; with ``episode_length`` L, per transition (L+1 entries hold L)."""
        per_entry = sum(t.element_size() * t[0].numel() for t in self._stored().values())
        return per_entry * (1 + 1 / episode_length) if episode_length else per_entry

    def sample(self, batch_size, window=0, window_obs=None):
        """A batch; with ``window`` T, also the next T actions and rewards, and the stacked observations of
        the first ``window_obs`` of those steps (default all T: an objective that needs only s_{t+1} saves
        the stacking of the others)."""
        starts, steps, lookahead_last = self._sample_starts(batch_size, max(self.nstep, window))
        n = self.nstep
        offsets = torch.arange(1, n + 1, device=self.device)
        rewards = self.reward[(starts[:, None] + offsets) % self.capacity]
        inside = offsets[None, :] <= steps[:, None]
        powers = self.discount ** torch.arange(n, device=self.device, dtype=torch.float32)
        nstep_return = (rewards * powers * inside).sum(1, keepdim=True)
        end = starts + steps
        alive = ~self.terminal[end % self.capacity]
        bootstrap = (self.discount ** steps.float()) * alive
        batch = Batch(obs=self._stack(starts), action=self.action[(starts + 1) % self.capacity],
                      reward=nstep_return, discount=bootstrap[:, None], next_obs=self._stack(end))
        if self.proprio is not None:
            batch.proprio = self.proprio[starts % self.capacity]
            batch.next_proprio = self.proprio[end % self.capacity]
        if window:
            offsets = torch.arange(1, window + 1, device=self.device)
            mask = offsets[None, :] <= lookahead_last[:, None]
            clamped = starts[:, None] + torch.minimum(offsets[None, :], lookahead_last[:, None])
            seen = window if window_obs is None else min(window_obs, window)
            batch.window_obs = self._stack(clamped[:, :seen].reshape(-1)).reshape(batch_size, seen,
                                                                                  *batch.obs.shape[1:])
            batch.window_action = self.action[clamped % self.capacity] * mask[..., None]
            batch.window_reward = self.reward[clamped % self.capacity] * mask
            batch.window_mask = mask.float()
        return batch

    def _sample_starts(self, batch_size, lookahead):
        """Uniform valid start entries, the number of n-step steps from each, and the steps to episode end."""
        newest = self.num_written - 1
        oldest = max(0, self.num_written - self.capacity)
        if newest - oldest < 1:
            raise UserError("the replay buffer holds no transition yet: raise num_seed_frames above 0")
        offsets = torch.arange(1, lookahead + 1, device=self.device)
        chosen, chosen_steps, chosen_lengths, found = [], [], [], 0
        for _ in range(1000):
            candidates = torch.randint(oldest, newest + 1, (2 * batch_size + 16,), device=self.device,
                                       generator=self.generator)
            slots = candidates % self.capacity
            ahead = candidates[:, None] + offsets
            written = ahead <= newest
            ends = self.last[ahead % self.capacity] & written
            has_end = ends.any(1)
            first_end = torch.where(has_end, ends.int().argmax(1) + 1, lookahead + 1)
            # Known future: up to the episode's end, or `lookahead` steps already written.
            complete = has_end | (candidates + lookahead <= newest)
            episode_start = candidates - self.position[slots]
            stack_kept = torch.maximum(episode_start, candidates - (self.frame_stack - 1)) >= oldest
            valid = ~self.last[slots] & complete & stack_kept
            good = candidates[valid]
            chosen.append(good)
            chosen_steps.append(torch.clamp(first_end[valid], max=self.nstep))
            chosen_lengths.append(first_end[valid])
            found += good.numel()
            if found >= batch_size:
                break
        else:
            raise UserError("the replay buffer has no complete transition to sample: store more steps first")
        return (torch.cat(chosen)[:batch_size], torch.cat(chosen_steps)[:batch_size],
                torch.cat(chosen_lengths)[:batch_size])

    def _stack(self, entries):
        """Stacked observations of entries (B,) -> (B, k*C, ...), repeating an episode's first frame."""
        back = torch.minimum(self._arange_k[None, :], self.position[entries % self.capacity][:, None].long())
        slots = ((entries[:, None] - back) % self.capacity).reshape(-1)  # (B*k,): row-wise copies, not a gather
        frames = self.obs.index_select(0, slots)  # (B*k, C, ...), ~8x faster than self.obs[slots] for frames
        return frames.reshape(entries.shape[0], -1, *frames.shape[2:])

    # --- checkpoints ---
    def _stored(self):
        arrays = {name: getattr(self, name) for name in ("obs", "action", "reward", "position", "last", "terminal")}
        if self.proprio is not None:
            arrays["proprio"] = self.proprio
        return arrays

    def state_dict(self):
        stored = min(self.num_written, self.capacity)
        return {
            "num_written": self.num_written,
            "episode_position": -1 if self._episode_position is None else self._episode_position,
            "generator": self.generator.get_state(),
            **{name: array[:stored].cpu().clone() for name, array in self._stored().items()},
        }

    def load_state_dict(self, state):
        stored = state["obs"].shape[0]
        arrays = self._stored()
        if stored > self.capacity or any(name not in state or tuple(state[name].shape[1:]) != tuple(a.shape[1:])
                                         for name, a in arrays.items()):
            raise UserError("the checkpoint's replay buffer does not fit this config (capacity, observation "
                            "shape or proprioception changed): use a new experiment name")
        for name, array in arrays.items():
            array[:stored] = state[name].to(self.device)
        self.num_written = int(state["num_written"])
        position = int(state["episode_position"])
        self._episode_position = None if position < 0 else position
        self.generator.set_state(state["generator"])
