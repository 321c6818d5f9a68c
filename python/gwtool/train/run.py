"""One episode's record from env infos (actions, rewards, wall forces, tip positions, zones)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gwtool.runs import Trajectory, write_trajectory


class EpisodeRecorder:
    """Accumulates one episode's actions, rewards, wall forces and tip positions from env infos."""

    def __init__(self, reset_info: dict[str, Any], zone_of: Any = None) -> None:
        self.tips = [np.asarray(reset_info["tip_px"], np.float32)] if "tip_px" in reset_info else None
        self.zone_of = zone_of
        self.zones = [zone_of(reset_info) or ""] if zone_of is not None else None
        self.actions: list[int] = []
        self.total_reward = 0.0
        self.max_force = 0.0
        self.info = reset_info
        self.truncated = False

    def step(self, action: int, reward: float, truncated: bool, info: dict[str, Any]) -> None:
        self.actions.append(int(action))
        self.total_reward += float(reward)
        self.max_force = max(self.max_force, float(info.get("max_wall_force", 0.0)))
        if self.tips is not None:
            self.tips.append(np.asarray(info["tip_px"], np.float32))
        if self.zones is not None:
            self.zones.append(self.zone_of(info) or "")
        self.truncated = truncated
        self.info = info

    def row(self, episode: int, wall_time_s: float) -> dict[str, Any]:
        """The episodes.csv row (operating time = simulated seconds of the episode)."""
        info = self.info
        return {
            "episode": episode,
            "target": str(info.get("goal", "")),
            "success": bool(info.get("success", False)),
            "steps": len(self.actions),
            "operating_time_s": float(info.get("episode_sim_time_s", 0.0)),
            "wall_time_s": float(wall_time_s),
            "total_reward": self.total_reward,
            "max_wall_force_n": self.max_force,
            "terminal_reason": str(info.get("terminal_reason", "")) or ("truncated" if self.truncated else ""),
        }

    def save_trajectory(self, folder: Path, episode: int) -> Path | None:
        """trajectories/episode_NNNNN.npz, when the environment reports tip positions."""
        if self.tips is None:
            return None
        zones = self.zones if self.zones is not None and any(self.zones) else None
        traj = Trajectory(episode, np.stack(self.tips), np.asarray(self.actions), str(self.info.get("goal", "")), zones)
        return write_trajectory(folder, episode, traj)
