"""Prioritised replay of single uint8 frames; frame stacks and n-step returns are built at sample time.

Storage: one slot per frame. An episode of T steps occupies T + 1 slots (linked by `prev`/`next`,
not necessarily contiguous): slot t holds the newest frame of state s_t and the transition taken
from it (a_t, r_t, terminated_t, truncated_t); the last slot holds only the final frame.
A transition becomes sampleable once its n-step window is complete (n later transitions are
stored) or its episode has ended. Demonstration slots are permanent: the write pointer skips them.

Priorities: p = loss + eps, eps = 1.0 for demonstration slots and 1e-3 for agent slots, chosen by
each sampled index's own flag; the tree holds p ** alpha; new transitions get the running max
priority. Importance weights w = (N P(i)) ** -beta normalised by the batch maximum, with beta
annealed linearly from beta0 to 1 over `beta_steps` agent transitions added.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import torch

from gwtool.agent.sumtree import SumTree
from gwtool.errors import GwtoolError


@dataclass
class ReplayBatch:
    """One sampled batch as torch tensors (uint8 stacks, newest frame last)."""

    obs: torch.Tensor  # (B, S, H, W) uint8
    actions: torch.Tensor  # (B,) int64
    rewards: torch.Tensor  # (B,) float32, one-step reward
    next_obs_1: torch.Tensor  # (B, S, H, W) uint8, state after one step
    done_1: torch.Tensor  # (B,) bool, terminated after one step (no bootstrap)
    returns_n: torch.Tensor  # (B,) float32, sum_{j<k} gamma^j r_{t+j}
    next_obs_n: torch.Tensor  # (B, S, H, W) uint8, state after k <= n steps
    discount_n: torch.Tensor  # (B,) float32, gamma^k
    done_n: torch.Tensor  # (B,) bool, terminated within the k steps
    horizon: torch.Tensor  # (B,) int64, k
    weights: torch.Tensor  # (B,) float32, importance-sampling weights
    is_demo: torch.Tensor  # (B,) bool
    indices: np.ndarray  # (B,) int64 slot indices (for priority updates)
    all_obs: torch.Tensor  # (3B, S, H, W) uint8: obs, next_obs_1, next_obs_n concatenated

    def to(self, device: torch.device) -> "ReplayBatch":
        """The batch's tensors on `device` (indices stay a host array for the priority update)."""
        moved = {f.name: getattr(self, f.name) for f in fields(self)}
        for name, value in moved.items():
            if isinstance(value, torch.Tensor):
                moved[name] = value.to(device, non_blocking=True)
        return ReplayBatch(**moved)


class PrioritizedReplay:
    """Proportional prioritised replay with permanent demonstration slots (Rainbow + DQfD)."""

    def __init__(
        self,
        capacity: int = 100_000,
        frame_shape: tuple[int, int] = (84, 84),
        stack: int = 4,
        n_step: int = 10,
        gamma: float = 0.99,
        alpha: float = 0.4,
        beta0: float = 0.6,
        beta_steps: int = 150_000,
        eps_agent: float = 1e-3,
        eps_demo: float = 1.0,
        seed: int = 0,
    ) -> None:
        self.capacity = int(capacity)
        self.frame_shape = tuple(int(s) for s in frame_shape)
        self.stack = int(stack)
        self.n_step = int(n_step)
        self.gamma = float(gamma)
        self.alpha = float(alpha)
        self.beta0 = float(beta0)
        self.beta_steps = int(beta_steps)
        self.eps_agent = float(eps_agent)
        self.eps_demo = float(eps_demo)
        c = self.capacity
        self.frames = np.zeros((c, *self.frame_shape), dtype=np.uint8)
        self.action = np.zeros(c, dtype=np.int64)
        self.reward = np.zeros(c, dtype=np.float32)
        self.terminated = np.zeros(c, dtype=bool)
        self.truncated = np.zeros(c, dtype=bool)
        self.demo = np.zeros(c, dtype=bool)
        self.active = np.zeros(c, dtype=bool)  # sampleable transition
        self.prev = np.arange(c, dtype=np.int64)
        self.next = np.full(c, -1, dtype=np.int64)
        self.episode = np.full(c, -1, dtype=np.int64)
        self.tree = SumTree(c)
        self.demo_tree = SumTree(c)
        self.rng = np.random.default_rng(seed)
        self.cursor = 0
        self.max_priority = 1.0
        self.agent_steps = 0
        self.n_active = 0
        self.n_demo_active = 0
        self._episodes = 0
        self._open_slot = -1  # slot of the current state's frame; -1 when no episode is open
        self._open_episode = -1
        self._pending: deque[int] = deque()

    @classmethod
    def from_config(cls, config: Any, frame_shape: tuple[int, int] = (84, 84), stack: int = 4) -> "PrioritizedReplay":
        """Build from an AgentConfig."""
        return cls(
            capacity=config.buffer_size,
            frame_shape=frame_shape,
            stack=stack,
            n_step=config.n_step,
            gamma=config.gamma,
            alpha=config.alpha,
            beta0=config.beta0,
            beta_steps=config.beta_steps,
            eps_agent=config.priority_eps_agent,
            eps_demo=config.priority_eps_demo,
            seed=config.seed,
        )

    # ------------------------------------------------------------------ writing
    def __len__(self) -> int:
        """Number of sampleable transitions."""
        return self.n_active

    @property
    def demo_transitions(self) -> int:
        return self.n_demo_active

    @property
    def beta(self) -> float:
        """Importance-sampling exponent, annealed from beta0 to 1 over the planned agent steps."""
        frac = min(1.0, self.agent_steps / self.beta_steps) if self.beta_steps > 0 else 1.0
        return self.beta0 + (1.0 - self.beta0) * frac

    def _frame(self, frame: np.ndarray) -> np.ndarray:
        frame = np.asarray(frame)
        if frame.shape != self.frame_shape:
            raise GwtoolError(f"replay frame has shape {frame.shape}, expected {self.frame_shape}")
        return frame.astype(np.uint8, copy=False)

    def _alloc(self) -> int:
        """Next writable slot from the cursor, skipping demonstration slots; clears what it overwrites."""
        slot = self.cursor
        if self.demo[slot]:  # only then search (the search is O(capacity))
            free = np.flatnonzero(~self.demo[slot:])
            if free.size:
                slot += int(free[0])
            else:
                free = np.flatnonzero(~self.demo[:slot])
                if not free.size:
                    raise GwtoolError(f"replay buffer (capacity {self.capacity}) is full of demonstrations")
                slot = int(free[0])
        self.cursor = (slot + 1) % self.capacity
        old = int(self.episode[slot])
        if old >= 0:
            if old == self._open_episode:
                raise GwtoolError(f"replay capacity {self.capacity} is too small for the current episode")
            # the next stack-1 slots of the old episode lose a frame of their stack: no longer sampleable
            succ = slot
            gone = [slot]
            for _ in range(self.stack - 1):
                succ = int(self.next[succ])
                if succ < 0 or self.episode[succ] != old:
                    break
                gone.append(succ)
            self._deactivate(np.array(gone, dtype=np.int64))
        self.prev[slot] = slot
        self.next[slot] = -1
        self.terminated[slot] = self.truncated[slot] = False
        self.demo[slot] = False
        return slot

    def _deactivate(self, slots: np.ndarray) -> None:
        slots = slots[self.active[slots]]
        if slots.size:
            self.n_active -= slots.size
            self.n_demo_active -= int(self.demo[slots].sum())
            self.active[slots] = False
            self.tree.update(slots, np.zeros(slots.size))
            self.demo_tree.update(slots, np.zeros(slots.size))

    def _activate(self, slots: list[int] | np.ndarray) -> None:
        slots = np.asarray(slots, dtype=np.int64)
        if not slots.size:
            return
        self.active[slots] = True
        self.n_active += slots.size
        value = np.full(slots.size, self.max_priority**self.alpha)
        self.tree.update(slots, value)
        demo = slots[self.demo[slots]]
        self.n_demo_active += demo.size
        self.demo_tree.update(demo, value[: demo.size])

    def start_episode(self, first_frame: np.ndarray) -> None:
        """Begin an agent episode with the frame observed at reset (an open episode is closed as truncated)."""
        frame = self._frame(first_frame)
        if self._open_slot >= 0:
            self._close_open_episode()
        slot = self._alloc()
        self.frames[slot] = frame
        self.episode[slot] = self._episodes
        self._open_episode = self._episodes
        self._episodes += 1
        self._open_slot = slot

    def _close_open_episode(self) -> None:
        last = self.prev[self._open_slot]
        if last != self._open_slot:  # at least one transition: the episode was cut off here
            self.truncated[last] = True
        self._activate(list(self._pending))
        self._pending.clear()
        self._open_slot = -1
        self._open_episode = -1

    def add(self, action: int, reward: float, next_frame: np.ndarray, terminated: bool, truncated: bool) -> None:
        """Store one agent step taken from the current state; `next_frame` is the newest frame after it."""
        if self._open_slot < 0:
            raise GwtoolError("replay.add called before replay.start_episode")
        frame = self._frame(next_frame)
        if not np.isfinite(reward):
            raise GwtoolError(f"replay.add got a non-finite reward {reward!r}")
        s = self._open_slot
        new = self._alloc()
        self.frames[new] = frame
        self.episode[new] = self._open_episode
        self.prev[new] = s
        self.next[s] = new
        self.action[s] = int(action)
        self.reward[s] = float(reward)
        self.terminated[s] = bool(terminated)
        self.truncated[s] = bool(truncated) and not terminated
        self._pending.append(s)
        self.agent_steps += 1
        self._open_slot = new
        if terminated or truncated:
            self._activate(list(self._pending))
            self._pending.clear()
            self._open_slot = -1
            self._open_episode = -1
        elif len(self._pending) >= self.n_step:
            self._activate([self._pending.popleft()])

    def add_demo_episode(
        self,
        frames: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        terminated: bool,
        truncated: bool,
    ) -> int:
        """Store a whole demonstration episode in permanent slots; returns its number of transitions.

        An episode that neither terminated nor was truncated (stopped early) bootstraps like a truncated one.
        """
        frames = np.asarray(frames)
        actions = np.asarray(actions).reshape(-1)
        rewards = np.asarray(rewards, dtype=np.float32).reshape(-1)
        t = len(actions)
        if frames.shape != (t + 1, *self.frame_shape) or len(rewards) != t:
            raise GwtoolError(
                f"demonstration episode frames {frames.shape}, actions {actions.shape}, rewards {rewards.shape} "
                f"do not form T+1 frames of {self.frame_shape} and T steps"
            )
        if t == 0:
            return 0
        if int(self.demo.sum()) + t + 1 > self.capacity - (self.stack + self.n_step + 1):
            raise GwtoolError(f"demonstrations do not fit in a replay buffer of capacity {self.capacity}")
        episode_id = self._episodes
        self._episodes += 1
        slots = []
        for i in range(t + 1):
            slot = self._alloc()
            self.frames[slot] = frames[i]
            self.episode[slot] = episode_id
            self.demo[slot] = True
            if slots:
                self.prev[slot] = slots[-1]
                self.next[slots[-1]] = slot
            slots.append(slot)
        body = np.array(slots[:-1], dtype=np.int64)
        self.action[body] = actions.astype(np.int64)
        self.reward[body] = rewards
        self.terminated[body[-1]] = bool(terminated)
        self.truncated[body[-1]] = not terminated
        self._activate(body)
        return t

    # ----------------------------------------------------------------- sampling
    def stacks(self, slots: np.ndarray) -> np.ndarray:
        """Frame stacks (len, stack, H, W) ending at `slots`, newest last; the first frame repeats at episode start.

        The result is a (len, stack, H, W) view of channels-last memory (len, H, W, stack): written that way
        by the gather itself, so the network's channels_last input needs no separate transpose.
        """
        chain = [np.asarray(slots, dtype=np.int64)]
        for _ in range(self.stack - 1):
            chain.append(self.prev[chain[-1]])
        out = np.empty((len(chain[0]), *self.frame_shape, self.stack), dtype=np.uint8)
        for c, idx in enumerate(chain[::-1]):
            out[..., c] = self.frames[idx]
        return out.transpose(0, 3, 1, 2)

    def n_step_targets(self, slots: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(returns, horizon k, terminated-within, slot of the state after k steps), never across an episode end."""
        cur = np.asarray(slots, dtype=np.int64).copy()
        ret = np.zeros(cur.shape, dtype=np.float64)
        horizon = np.zeros(cur.shape, dtype=np.int64)
        done = np.zeros(cur.shape, dtype=bool)
        last = cur.copy()
        alive = np.ones(cur.shape, dtype=bool)
        for j in range(self.n_step):
            ret += np.where(alive, self.gamma**j * self.reward[cur], 0.0)
            horizon += alive
            last = np.where(alive, cur, last)
            done |= alive & self.terminated[cur]
            alive &= ~(self.terminated[cur] | self.truncated[cur])
            cur = np.where(alive, self.next[cur], cur)
        return ret, horizon, done, self.next[last]

    def sample(self, batch_size: int, beta: float | None = None, demo_only: bool = False) -> ReplayBatch:
        """Prioritised sample of `batch_size` transitions (only demonstrations when `demo_only`)."""
        tree = self.demo_tree if demo_only else self.tree
        n = self.n_demo_active if demo_only else self.n_active
        if n == 0:
            raise GwtoolError("replay has no " + ("demonstration " if demo_only else "") + "transitions to sample")
        beta = self.beta if beta is None else float(beta)
        idx = tree.sample(batch_size, self.rng)
        probs = tree.get(idx) / tree.total
        weights = (n * probs) ** (-beta)
        weights /= weights.max()
        ret, horizon, done_n, next_n = self.n_step_targets(idx)
        next_1 = self.next[idx]
        obs = self.stacks(np.concatenate([idx, next_1, next_n]))
        all_obs = torch.from_numpy(obs)
        b = batch_size
        return ReplayBatch(
            obs=all_obs[:b],
            actions=torch.from_numpy(self.action[idx]),
            rewards=torch.from_numpy(self.reward[idx]),
            next_obs_1=all_obs[b : 2 * b],
            done_1=torch.from_numpy(self.terminated[idx]),
            returns_n=torch.from_numpy(ret.astype(np.float32)),
            next_obs_n=all_obs[2 * b :],
            discount_n=torch.from_numpy((self.gamma**horizon).astype(np.float32)),
            done_n=torch.from_numpy(done_n),
            horizon=torch.from_numpy(horizon),
            weights=torch.from_numpy(weights.astype(np.float32)),
            is_demo=torch.from_numpy(self.demo[idx]),
            indices=idx,
            all_obs=all_obs,
        )

    def priority_eps(self, indices: np.ndarray) -> np.ndarray:
        """Priority epsilon of each index by its own demo flag (1.0 demonstration, 1e-3 agent)."""
        return np.where(self.demo[indices], self.eps_demo, self.eps_agent)

    def update_priorities(self, indices: np.ndarray, losses: np.ndarray) -> None:
        """Set p = loss + eps(flag of each index); repeated indices are written once (last value)."""
        indices = np.asarray(indices, dtype=np.int64).reshape(-1)
        losses = np.asarray(losses, dtype=np.float64).reshape(-1)
        keep = self.active[indices]
        indices, losses = indices[keep], losses[keep]
        if not indices.size:
            return
        p = np.abs(losses) + self.priority_eps(indices)
        self.max_priority = max(self.max_priority, float(p.max()))
        value = p**self.alpha
        self.tree.update(indices, value)
        demo = self.demo[indices]
        self.demo_tree.update(indices[demo], value[demo])

    # -------------------------------------------------------------- persistence
    _ARRAYS = ("frames", "action", "reward", "terminated", "truncated", "demo", "active", "prev", "next", "episode")

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume sampling exactly (arrays as tensors for torch.save)."""
        state: dict[str, Any] = {k: torch.from_numpy(getattr(self, k).copy()) for k in self._ARRAYS}
        state["leaves"] = torch.from_numpy(self.tree.leaves().copy())
        state["scalars"] = {
            "capacity": self.capacity,
            "frame_shape": list(self.frame_shape),
            "stack": self.stack,
            "n_step": self.n_step,
            "cursor": self.cursor,
            "max_priority": self.max_priority,
            "agent_steps": self.agent_steps,
            "episodes": self._episodes,
            "open_slot": self._open_slot,
            "open_episode": self._open_episode,
            "pending": list(self._pending),
        }
        state["rng"] = self.rng.bit_generator.state
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        sc = state["scalars"]
        if sc["capacity"] != self.capacity or tuple(sc["frame_shape"]) != self.frame_shape or sc["stack"] != self.stack:
            raise GwtoolError(
                f"saved replay (capacity {sc['capacity']}, frames {sc['frame_shape']}) does not match this one "
                f"(capacity {self.capacity}, frames {list(self.frame_shape)})"
            )
        for k in self._ARRAYS:
            getattr(self, k)[...] = state[k].numpy()
        self.tree.leaves()[...] = state["leaves"].numpy()
        self.tree.rebuild()
        self.demo_tree.leaves()[...] = np.where(self.demo, self.tree.leaves(), 0.0)
        self.demo_tree.rebuild()
        self.n_active = int(self.active.sum())
        self.n_demo_active = int((self.active & self.demo).sum())
        self.cursor = int(sc["cursor"])
        self.max_priority = float(sc["max_priority"])
        self.agent_steps = int(sc["agent_steps"])
        self._episodes = int(sc["episodes"])
        self._open_slot = int(sc["open_slot"])
        self._open_episode = int(sc["open_episode"])
        self._pending = deque(int(s) for s in sc["pending"])
        self.rng.bit_generator.state = state["rng"]
