"""A tiny pixel environment for testing the agent: walk a marker towards the goal side shown in the image.

Observation (4, 84, 84) uint8 stacks like GuidewireEnv. A bright block (the "tip") sits on one of
`n_cells` cells of a row; a grey bar at the left or right edge marks the goal side, drawn anew each
episode, so the policy must read the image. Actions: 0 move right, 1 move left, 2 stay.
Reward -0.05 per step, 0 on the step that reaches the goal cell (terminated); truncated after
`max_steps`. Optimal returns lie in [-0.3, 0], inside the agent's [-2, 0] support.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class ToyGoalSideEnv(gym.Env):
    """One-row corridor with the goal at a random end; a correct agent learns it in a few hundred updates."""

    metadata = {"render_modes": []}

    def __init__(self, n_cells: int = 7, max_steps: int = 20, step_reward: float = -0.05) -> None:
        self.n_cells = n_cells
        self.max_steps = max_steps
        self.step_reward = step_reward
        self.observation_space = gym.spaces.Box(0, 255, (4, 84, 84), dtype=np.uint8)
        self.action_space = gym.spaces.Discrete(3)
        self._cell_px = 60 // n_cells
        self.pos = 0
        self.goal = 0
        self.t = 0
        self._stack = np.zeros((4, 84, 84), dtype=np.uint8)

    @property
    def last_frame(self) -> np.ndarray:
        return self._stack[-1]

    def _frame(self) -> np.ndarray:
        f = np.zeros((84, 84), dtype=np.uint8)
        bar = slice(2, 8) if self.goal == 0 else slice(76, 82)
        f[10:74, bar] = 128
        x0 = 12 + self.pos * self._cell_px
        f[36:48, x0 : x0 + self._cell_px - 1] = 255
        return f

    def _push(self, frame: np.ndarray, reset: bool) -> np.ndarray:
        if reset:
            self._stack[:] = frame
        else:
            self._stack = np.concatenate([self._stack[1:], frame[None]], axis=0)
        return self._stack.copy()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.goal = 0 if self.np_random.random() < 0.5 else self.n_cells - 1
        start = [c for c in range(1, self.n_cells - 1)]
        self.pos = int(self.np_random.choice(start))
        self.t = 0
        return self._push(self._frame(), True), {"goal": self.goal}

    def expert_action(self) -> int:
        """The optimal action (move towards the goal)."""
        return 0 if self.goal > self.pos else 1

    def step(self, action: int):
        self.t += 1
        if action == 0:
            self.pos = min(self.pos + 1, self.n_cells - 1)
        elif action == 1:
            self.pos = max(self.pos - 1, 0)
        success = self.pos == self.goal
        reward = 0.0 if success else self.step_reward
        truncated = not success and self.t >= self.max_steps
        obs = self._push(self._frame(), False)
        return obs, reward, success, truncated, {"success": success, "goal": self.goal}
