"""The environment of a run (GuidewireEnv or any Gymnasium env with the same spaces) and tip zones.

Every episode resets the environment with a seed derived from (run seed, phase, episode index), so an
episode's randomness (goal, initial random motion) depends on nothing else: runs are reproducible and
a resumed run needs no stored environment RNG.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gwtool.errors import GwtoolError
from gwtool.train.config import RunConfig

ZONE_ORDER = ("proximal", "medial", "distal")
OBS_SHAPE = (4, 84, 84)
N_ACTIONS = 3
_PHASES = {"fill": 1, "train": 2, "eval": 3}


def episode_seed(run_seed: int, phase: str, index: int) -> int:
    """Seed of one episode's reset: a hash of the run seed, the phase and the episode index."""
    return int(np.random.SeedSequence([int(run_seed) & 0xFFFFFFFF, _PHASES[phase], int(index)]).generate_state(1)[0])


def make_env(cfg: RunConfig) -> Any:
    """Build the run's environment: GuidewireEnv gets phantom, stage, targets and EnvConfig overrides;
    another env_id ("module:Class" or a registered Gymnasium id) gets `cfg.env` as keyword arguments."""
    import gymnasium as gym

    if cfg.guidewire:
        import gwtool.env  # noqa: F401  (registers gwtool/Guidewire-v0)

        kwargs: dict[str, Any] = dict(phantom=cfg.phantom, stage=cfg.stage, targets=cfg.targets,
                                      max_steps=cfg.max_steps, seed=cfg.seed, config=dict(cfg.env) or None)
    else:
        kwargs = dict(cfg.env)
    if ":" in cfg.env_id:
        import importlib

        module, _, name = cfg.env_id.partition(":")
        try:
            env_class = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as exc:
            raise GwtoolError(f"cannot find environment class {cfg.env_id!r}: {exc}") from None
        env = env_class(**kwargs)
    else:
        try:
            env = gym.make(cfg.env_id, **kwargs)
        except gym.error.Error as exc:
            raise GwtoolError(f"cannot make environment {cfg.env_id!r}: {exc}") from None
    check_spaces(env, cfg.env_id)
    return env


def check_spaces(env: Any, name: str) -> None:
    """The agent expects (4, 84, 84) uint8 observations and Discrete(3) actions."""
    obs, act = env.observation_space, env.action_space
    if tuple(obs.shape) != OBS_SHAPE or obs.dtype != np.uint8 or getattr(act, "n", None) != N_ACTIONS:
        raise GwtoolError(f"environment {name!r} has observations {obs} and actions {act}; need uint8 {OBS_SHAPE}, Discrete(3)")


class ZoneLocator:
    """Zone (proximal/medial/distal) of the tip, for the mixed fill of Table 1 (M3, D1, D2) and trajectories.

    Uses info["zone"] when the environment reports it. Otherwise the phantom's own definition (paper,
    Figure 2a; gwtool.phantom.targets.main_distance): the nearest centreline point, its path distance along
    the main vessel (a side branch counts at its origin), and the zone interval holding that distance.
    Phantoms without a centreline graph fall back to the nearest target path: the most proximal zone whose
    target paths pass within `tol_px` of the closest one.
    """

    def __init__(self, phantom: Any | None = None, tol_px: float = 2.0) -> None:
        from scipy.spatial import cKDTree

        self.tol_px = tol_px
        self._targets = getattr(phantom, "targets", None)
        self._main: tuple[Any, np.ndarray, dict] | None = None
        self._trees: list[tuple[str, Any]] = []
        if phantom is None:
            return
        if all(hasattr(phantom, k) for k in ("graph", "vessels", "zones")) and phantom.graph.number_of_edges():
            from gwtool.phantom.targets import main_distance

            points, dist = [], []
            for u, v, data in phantom.graph.edges(data=True):
                poly = np.asarray(data["polyline"], float)
                points.append(poly)
                dist.append([main_distance(phantom.graph, phantom.vessels, (u, v), i) for i in range(len(poly))])
            self._main = (cKDTree(np.concatenate(points)), np.concatenate(dist), dict(phantom.zones))
            return
        by_zone: dict[str, list[np.ndarray]] = {}
        for target in phantom.targets.values():
            by_zone.setdefault(str(target.zone), []).append(_densify(np.asarray(target.path_px, float)))
        order = sorted(by_zone, key=lambda z: ZONE_ORDER.index(z) if z in ZONE_ORDER else len(ZONE_ORDER))
        self._trees = [(z, cKDTree(np.concatenate(by_zone[z]))) for z in order]

    def main_distance(self, info: dict[str, Any]) -> float | None:
        """Path distance (px) along the main vessel of the tip's nearest centreline point (a side branch: its
        origin's); None without a tip position or a centreline graph."""
        if self._main is None or "tip_px" not in info:
            return None
        tree, dist, _ = self._main
        return float(dist[tree.query(np.asarray(info["tip_px"], float)[:2])[1]])

    def reach_px(self, zones: list[str]) -> float | None:
        """Where along the main vessel the episodes of a model trained on the targets of `zones` ended: the edge
        of the farthest target's goal disc (its main distance minus the goal radius); None without a graph or
        such targets. Beyond it that model has never acted."""
        if self._main is None or self._targets is None:
            return None
        reach = [self.main_distance({"tip_px": t.position_px}) - float(t.goal_radius_px)
                 for t in self._targets.values() if str(t.zone) in zones]
        return max(reach) if reach else None

    def __call__(self, info: dict[str, Any]) -> str | None:
        if "zone" in info:
            return str(info["zone"])
        if "tip_px" not in info:
            return None
        tip = np.asarray(info["tip_px"], float)[:2]
        if self._main is not None:
            from gwtool.phantom.zones import zone_of

            return zone_of(self.main_distance(info), self._main[2])
        if not self._trees:
            return None
        dists = [tree.query(tip)[0] for _, tree in self._trees]
        best = min(dists)
        for (zone, _), d in zip(self._trees, dists):
            if d <= best + self.tol_px:
                return zone
        return None


def _densify(path: np.ndarray, step_px: float = 1.0) -> np.ndarray:
    """Resample a polyline so consecutive points are at most `step_px` apart."""
    if len(path) < 2:
        return path
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / step_px)) + 1))
    return np.stack([np.interp(t, s, path[:, 0]), np.interp(t, s, path[:, 1])], axis=1)
