"""Running the scripted expert through whole episodes: demonstrations, navigation summaries, path pictures."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gwtool.env.env import GuidewireEnv


@dataclass
class ExpertEpisode:
    """One expert episode: frames, actions, rewards, tip track, final wire and the end-of-episode info."""

    target: str
    seed: int
    frames: list[np.ndarray] = field(default_factory=list)
    actions: list[int] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    tip_px: list[np.ndarray] = field(default_factory=list)
    key_times: list[float] = field(default_factory=list)
    wire_px: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    terminated: bool = False
    truncated: bool = False
    max_wall_force: float = 0.0
    wall_time_s: float = 0.0

    @property
    def success(self) -> bool:
        return bool(self.info.get("success", False))

    @property
    def steps(self) -> int:
        return len(self.actions)

    @property
    def total_reward(self) -> float:
        return float(np.sum(self.rewards)) if self.rewards else 0.0

    @property
    def operating_time_s(self) -> float:
        return float(self.info.get("episode_sim_time_s", 0.0))

    def to_demo(self, env: GuidewireEnv):
        """The episode as a gwtool.demo.format DemoEpisode (source "script")."""
        from gwtool.demo.format import DemoEpisode

        return DemoEpisode(
            frames=np.stack(self.frames),
            actions=np.asarray(self.actions, dtype=np.int64),
            rewards=np.asarray(self.rewards, dtype=np.float32),
            tip_px=np.stack(self.tip_px),
            key_times=np.asarray(self.key_times, dtype=np.float64),
            target=self.target,
            source="script",
            phantom=str(env.phantom.id),
            phantom_hash=str(env.phantom.hash),
            success=self.success,
            terminated=self.terminated,
            truncated=self.truncated,
            terminal_reason=str(self.info.get("terminal_reason", "")),
            operator="scripted-expert",
            seed=self.seed,
        )


def run_expert_episode(env: GuidewireEnv, target: str, seed: int) -> ExpertEpisode:
    """Reset on `target` with `seed` and let the scripted expert act until the episode ends."""
    _, info = env.reset(seed=seed, options={"target": target})
    ep = ExpertEpisode(target=target, seed=seed)
    ep.frames.append(env.last_frame.copy())
    ep.tip_px.append(np.asarray(info["tip_px"], dtype=np.float32))
    t = 0.0
    while True:
        a = env.expert_action()
        ep.key_times.append(t)
        _, r, terminated, truncated, info = env.step(a)
        t += info["sim_time_s"]
        ep.actions.append(int(a))
        ep.rewards.append(float(r))
        ep.frames.append(env.last_frame.copy())
        ep.tip_px.append(np.asarray(info["tip_px"], dtype=np.float32))
        ep.max_wall_force = max(ep.max_wall_force, info["max_wall_force"])
        ep.wall_time_s += info["wall_time_s"]
        if terminated or truncated:
            break
    ep.terminated, ep.truncated, ep.info = terminated, truncated, info
    ep.wire_px = env.wire_px()
    return ep


_TRACE_COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (214, 39, 40), (140, 86, 75),
                  (227, 119, 194), (23, 190, 207)]


def path_picture(env: GuidewireEnv, episodes: list[ExpertEpisode], scale: int = 2) -> np.ndarray:
    """RGB picture of the phantom with each episode's tip path and final wire in its own colour, goals
    as rings, terminal signals in red, and a legend panel on the right."""
    import cv2

    from gwtool.env.render import OverviewRenderer

    ov = OverviewRenderer(env.phantom.mask, env.phantom.catheter_path_px, scale=scale)
    img = ov.base.copy()
    for k, ep in enumerate(episodes):
        colour = _TRACE_COLOURS[k % len(_TRACE_COLOURS)]
        spec = env.specs.get(ep.target)
        if spec is not None:
            for c in spec.terminals_px:
                ov._disc(img, c, spec.terminal_radius_px, (220, 0, 0))
            ov._disc(img, spec.goal_px, spec.goal_radius_px, colour, filled=False)
        if ep.wire_px is not None:
            cv2.polylines(img, [ov._pts(ep.wire_px)], False, tuple(int(0.55 * c) for c in colour), 2 * scale, cv2.LINE_AA, 4)
        trace = np.asarray(ep.tip_px, dtype=np.float64)
        if len(trace) >= 2:
            cv2.polylines(img, [ov._pts(trace)], False, colour, max(1, scale), cv2.LINE_AA, 4)
        ov._disc(img, trace[-1], 2.5, colour)
    labels = [f"{ep.target}: {'reached' if ep.success else ep.info.get('terminal_reason', '') or 'not reached'}, {ep.steps} steps"
              for ep in episodes]
    width = max([cv2.getTextSize(t, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)[0][0] for t in labels] + [250]) + 64
    panel = np.full((img.shape[0], width, 3), 255, np.uint8)
    cv2.putText(panel, f"{env.phantom.id}: scripted expert", (12, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
    for k, label in enumerate(labels):
        colour = _TRACE_COLOURS[k % len(_TRACE_COLOURS)]
        y = 62 + 26 * k
        cv2.line(panel, (12, y - 5), (40, y - 5), colour, 3, cv2.LINE_AA)
        cv2.putText(panel, label, (48, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    y = 62 + 26 * len(episodes) + 10
    for text, colour in (("tip path (thin), final wire (thick)", (90, 90, 90)), ("goal: ring", (90, 90, 90)), ("terminal signal", (220, 0, 0))):
        cv2.putText(panel, text, (12, y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
        y += 22
    return np.concatenate([img, panel], axis=1)
