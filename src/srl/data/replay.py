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

**Lanes.** With N environments stepped together, each writes its episodes into a lane of its own (a ring
of ``capacity / N`` entries), so an episode's entries stay contiguous; a candidate is drawn uniformly over
every stored entry of every lane. One lane is exactly the single-environment buffer.

**Without a host sync** (``sync_free``, the device data path): rejection needs the host to count the valid
candidates of each draw, a round trip that stalls a GPU's queue. Instead one draw of 2B + 16 candidates is
made and its first B valid ones kept, in draw order: exactly the batch rejection gives whenever its first
draw suffices. Less than 1 in 10^9 draws falls short once the buffer holds a few episodes (fewer than B
valid among 2B + 16 needs over half of them invalid, and at most one entry per episode plus the open
episode's last ``max(n, T)`` are); a short draw repeats its valid candidates rather than wait for the host.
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
                 device="cpu", seed=0, proprio_dim=0, num_lanes=1, sync_free=False):
        self.num_lanes = int(num_lanes)
        self.lane_capacity = int(capacity) // self.num_lanes
        if self.lane_capacity <= max(nstep, frame_stack):
            raise UserError(f"replay_buffer_size={capacity} leaves {self.lane_capacity} entries to each of "
                            f"{self.num_lanes} environments: raise it or lower num_envs")
        self.capacity = self.lane_capacity * self.num_lanes
        self.frame_stack = frame_stack
        self.nstep = nstep
        self.discount = discount
        self.device = torch.device(device)
        self.sync_free = sync_free
        self.obs = torch.empty((self.capacity, *obs_shape), dtype=obs_dtype, device=self.device)
        self.action = torch.zeros((self.capacity, action_dim), dtype=torch.float32, device=self.device)
        self.reward = torch.zeros(self.capacity, dtype=torch.float32, device=self.device)
        self.position = torch.zeros(self.capacity, dtype=torch.int32, device=self.device)  # t within episode
        self.last = torch.zeros(self.capacity, dtype=torch.bool, device=self.device)
        self.terminal = torch.zeros(self.capacity, dtype=torch.bool, device=self.device)
        self.proprio = (torch.zeros((self.capacity, proprio_dim), dtype=torch.float32, device=self.device)
                        if proprio_dim else None)
        # Per lane: entries written since the start (entry g lives in slot lane * lane_capacity + g % lane_capacity),
        # and t of the newest entry while an episode is open, else None.
        self.lane_written = [0] * self.num_lanes
        self._episode_position = [None] * self.num_lanes
        self._checked_once = False  # the sync-free path counts valid candidates on the host once only
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(seed)
        self._arange_k = torch.arange(frame_stack - 1, -1, -1, device=self.device)  # k-1 .. 0 frames back

    @property
    def num_written(self):
        return sum(self.lane_written)

    # --- writing ---
    def add_first(self, obs, proprio=None, lane=0):
        """Start an episode with its reset observation (an open episode is closed as truncated)."""
        self._check_proprio(proprio)
        if self._episode_position[lane] is not None:
            self.last[self._slot(lane, self.lane_written[lane] - 1)] = True
        self._write(lane, obs, action=None, reward=0.0, position=0, last=False, terminal=False, proprio=proprio)
        self._episode_position[lane] = 0

    def add(self, action, reward, next_obs, terminated, truncated, proprio=None, lane=0):
        """Append one transition of the lane's open episode: the action taken, its reward, what it led to."""
        if self._episode_position[lane] is None:
            raise RuntimeError("ReplayBuffer.add called before add_first")
        self._check_proprio(proprio)
        done = bool(terminated or truncated)
        position = self._episode_position[lane] + 1
        self._write(lane, next_obs, action, reward, position, done, bool(terminated), proprio)
        self._episode_position[lane] = None if done else position

    def _check_proprio(self, proprio):
        # Before anything is written: a full ring would otherwise lose its oldest entry to a refused call.
        if self.proprio is not None and proprio is None:
            raise ValueError("this buffer stores proprioception: pass proprio= with every observation")
        if self.proprio is None and proprio is not None:
            raise ValueError("this buffer stores no proprioception: build it with proprio_dim > 0")

    def _slot(self, lane, entry):
        return lane * self.lane_capacity + entry % self.lane_capacity

    def _stage(self, value, dtype=None):
        """A host array as a tensor for the storage; to a GPU through pinned memory, without a host sync."""
        value = torch.as_tensor(value, dtype=dtype)
        if self.device.type == "cuda":
            value = value.pin_memory().to(self.device, non_blocking=True)
        return value

    def _write(self, lane, obs, action, reward, position, last, terminal, proprio=None):
        slot = self._slot(lane, self.lane_written[lane])
        self.obs[slot] = self._stage(obs)
        if self.proprio is not None:
            self.proprio[slot] = self._stage(proprio, torch.float32)
        if action is None:
            self.action[slot] = 0.0
        else:
            self.action[slot] = self._stage(action, torch.float32)
        self.reward[slot] = float(reward)
        self.position[slot] = position
        self.last[slot] = last
        self.terminal[slot] = terminal
        self.lane_written[lane] += 1

    # --- reading ---
    def __len__(self):
        """Number of stored transitions (entries that end a transition; slots never written hold t = 0)."""
        return int((self.position > 0).sum())

    def bytes_per_transition(self, episode_length=None):
        """Allocated bytes per stored entry; with ``episode_length`` L, per transition (L+1 entries hold L)."""
        per_entry = sum(t.element_size() * t[0].numel() for t in self._stored().values())
        return per_entry * (1 + 1 / episode_length) if episode_length else per_entry

    def sample(self, batch_size, window=0, window_obs=None):
        """A batch; with ``window`` T, also the next T actions and rewards, and the stacked observations of
        the first ``window_obs`` of those steps (default all T: an objective that needs only s_{t+1} saves
        the stacking of the others)."""
        lanes, starts, steps, lookahead_last = self._sample_starts(batch_size, max(self.nstep, window))
        slot = lambda entries: self._slots(lanes, entries)  # noqa: E731 - lanes broadcast over a window axis
        n = self.nstep
        offsets = torch.arange(1, n + 1, device=self.device)
        rewards = self.reward[slot(starts[:, None] + offsets)]
        inside = offsets[None, :] <= steps[:, None]
        powers = self.discount ** torch.arange(n, device=self.device, dtype=torch.float32)
        nstep_return = (rewards * powers * inside).sum(1, keepdim=True)
        end = starts + steps
        alive = ~self.terminal[slot(end)]
        bootstrap = (self.discount ** steps.float()) * alive
        batch = Batch(obs=self._stack(lanes, starts), action=self.action[slot(starts + 1)],
                      reward=nstep_return, discount=bootstrap[:, None], next_obs=self._stack(lanes, end))
        if self.proprio is not None:
            batch.proprio = self.proprio[slot(starts)]
            batch.next_proprio = self.proprio[slot(end)]
        if window:
            offsets = torch.arange(1, window + 1, device=self.device)
            mask = offsets[None, :] <= lookahead_last[:, None]
            clamped = starts[:, None] + torch.minimum(offsets[None, :], lookahead_last[:, None])
            seen = window if window_obs is None else min(window_obs, window)
            window_lanes = None if lanes is None else lanes[:, None].expand(-1, seen).reshape(-1)
            batch.window_obs = self._stack(window_lanes, clamped[:, :seen].reshape(-1)).reshape(
                batch_size, seen, *batch.obs.shape[1:])
            batch.window_action = self.action[slot(clamped)] * mask[..., None]
            batch.window_reward = self.reward[slot(clamped)] * mask
            batch.window_mask = mask.float()
        return batch

    def _slots(self, lanes, entries):
        """Storage slots of entries; ``lanes`` (B,) is None with one lane, else it broadcasts against (B, ...)."""
        if lanes is None:
            return entries % self.lane_capacity
        lanes = lanes.reshape(lanes.shape + (1,) * (entries.dim() - lanes.dim()))
        return lanes * self.lane_capacity + entries % self.lane_capacity

    def _draw(self, count):
        """``count`` entries uniform over everything stored: (lanes or None, entries, newest, oldest), the last
        two per candidate (plain ints with one lane)."""
        stored = [min(written, self.lane_capacity) for written in self.lane_written]
        oldest = [written - kept for written, kept in zip(self.lane_written, stored)]
        if self.num_lanes == 1:
            entries = torch.randint(oldest[0], self.lane_written[0], (count,), device=self.device,
                                    generator=self.generator)
            return None, entries, self.lane_written[0] - 1, oldest[0]
        # Host counts to the device without a sync: three small vectors through pinned memory.
        table = self._stage([stored, oldest, self.lane_written], torch.int64)
        ends = torch.cumsum(table[0], 0)
        drawn = torch.randint(0, sum(stored), (count,), device=self.device, generator=self.generator)
        lanes = torch.searchsorted(ends, drawn, right=True)
        entries = table[1][lanes] + drawn - (ends[lanes] - table[0][lanes])
        return lanes, entries, table[2][lanes] - 1, table[1][lanes]

    def _valid(self, count, lookahead):
        """A draw of candidates, which of them are valid starts, and the steps from each to its episode's end
        (``lookahead + 1`` if that lies beyond ``lookahead``)."""
        lanes, candidates, newest, oldest = self._draw(count)
        offsets = torch.arange(1, lookahead + 1, device=self.device)
        ahead = candidates[:, None] + offsets
        newest_ahead = newest if lanes is None else newest[:, None]
        written = ahead <= newest_ahead
        ends = self.last[self._slots(lanes, ahead)] & written
        has_end = ends.any(1)
        first_end = torch.where(has_end, ends.int().argmax(1) + 1, lookahead + 1)
        slots = self._slots(lanes, candidates)
        # Known future: up to the episode's end, or `lookahead` steps already written.
        complete = has_end | (candidates + lookahead <= newest)
        episode_start = candidates - self.position[slots]
        stack_kept = torch.maximum(episode_start, candidates - (self.frame_stack - 1)) >= oldest
        valid = ~self.last[slots] & complete & stack_kept
        return lanes, candidates, valid, first_end

    def _sample_starts(self, batch_size, lookahead):
        """Uniform valid start entries (with their lanes), the number of n-step steps from each, and the steps
        to episode end."""
        if all(written - max(0, written - self.lane_capacity) < 2 for written in self.lane_written):
            raise UserError("the replay buffer holds no transition yet: raise num_seed_frames above 0")
        draw = 2 * batch_size + 16
        if self.sync_free:
            lanes, candidates, valid, first_end = self._valid(draw, lookahead)
            if not self._checked_once:  # one host count, so an empty buffer is refused rather than sampled
                if not bool(valid.any()):
                    raise UserError("the replay buffer has no complete transition to sample: store more steps first")
                self._checked_once = True
            order = torch.sort((~valid).to(torch.uint8), stable=True).indices  # valid first, in draw order
            count = valid.sum().clamp(min=1)
            pick = order[torch.arange(batch_size, device=self.device) % count]
            return (None if lanes is None else lanes[pick], candidates[pick],
                    torch.clamp(first_end[pick], max=self.nstep), first_end[pick])
        chosen, found = [], 0
        for _ in range(1000):
            lanes, candidates, valid, first_end = self._valid(draw, lookahead)
            chosen.append((None if lanes is None else lanes[valid], candidates[valid], first_end[valid]))
            found += chosen[-1][1].numel()
            if found >= batch_size:
                break
        else:
            raise UserError("the replay buffer has no complete transition to sample: store more steps first")
        lanes = None if self.num_lanes == 1 else torch.cat([c[0] for c in chosen])[:batch_size]
        starts = torch.cat([c[1] for c in chosen])[:batch_size]
        lengths = torch.cat([c[2] for c in chosen])[:batch_size]
        return lanes, starts, torch.clamp(lengths, max=self.nstep), lengths

    def _stack(self, lanes, entries):
        """Stacked observations of entries (B,) -> (B, k*C, ...), repeating an episode's first frame."""
        back = torch.minimum(self._arange_k[None, :], self.position[self._slots(lanes, entries)][:, None].long())
        slots = self._slots(lanes, entries[:, None] - back).reshape(-1)  # (B*k,): row-wise copies, not a gather
        frames = self.obs.index_select(0, slots)  # (B*k, C, ...), ~8x faster than self.obs[slots] for frames
        return frames.reshape(entries.shape[0], -1, *frames.shape[2:])

    # --- checkpoints ---
    def _stored(self):
        arrays = {name: getattr(self, name) for name in ("obs", "action", "reward", "position", "last", "terminal")}
        if self.proprio is not None:
            arrays["proprio"] = self.proprio
        return arrays

    def _stored_slots(self):
        """The written slots, lane after lane (a prefix of each lane's ring)."""
        return [(lane * self.lane_capacity, min(written, self.lane_capacity))
                for lane, written in enumerate(self.lane_written)]

    def state_dict(self):
        positions = [-1 if p is None else p for p in self._episode_position]
        return {
            "num_written": self.num_written,
            "lane_written": list(self.lane_written),
            "episode_position": positions[0] if self.num_lanes == 1 else positions,
            "generator": self.generator.get_state(),
            **{name: torch.cat([array[start:start + kept] for start, kept in self._stored_slots()]).cpu().clone()
               for name, array in self._stored().items()},
        }

    def load_state_dict(self, state):
        lane_written = [int(w) for w in state.get("lane_written", [state["num_written"]])]
        positions = state["episode_position"]
        positions = [int(p) for p in positions] if isinstance(positions, (list, tuple)) else [int(positions)]
        arrays = self._stored()
        if len(lane_written) != self.num_lanes or any(
                name not in state or tuple(state[name].shape[1:]) != tuple(a.shape[1:]) for name, a in arrays.items()
        ) or state["obs"].shape[0] != sum(min(w, self.lane_capacity) for w in lane_written):
            raise UserError("the checkpoint's replay buffer does not fit this config (capacity, number of "
                            "environments, observation shape or proprioception changed): use a new experiment name")
        self.lane_written = lane_written
        offset = 0
        for start, kept in self._stored_slots():
            for name, array in arrays.items():
                array[start:start + kept] = state[name][offset:offset + kept].to(self.device)
            offset += kept
        self._episode_position = [None if p < 0 else p for p in positions]
        self.generator.set_state(state["generator"])
