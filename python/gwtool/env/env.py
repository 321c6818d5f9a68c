"""GuidewireEnv: the Gymnasium environment where the rodsim wire, a phantom and the paper's task meet.

Actions Discrete(3) (forward, backward, rotate; paper "Action"), observation uint8 (4, 84, 84) focus
windows newest last (paper "State"), rewards and episode end per the paper's "Rewards"; physics is the
real rodsim Wire inside the phantom's lumen, reset from a snapshot plus a short random initial motion.
The wire lives in a backend (gwtool.env.backend): the simulator by default, or a robot seen through a
camera (`backend="robot://HOST:PORT"`), with the same task, reward and rendering code.
"""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Any, Mapping, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from gwtool.env.actions import FORWARD, ROTATE, RollerDrive
from gwtool.env.backend import make_backend, project_px
from gwtool.env.config import EnvConfig
from gwtool.env.expert import ScriptedExpert
from gwtool.env.render import FocusRenderer, OverviewRenderer
from gwtool.env.task import MAX_STEPS, SIM_ERROR, TaskSpec, TaskTracker
from gwtool.errors import GwtoolError
from gwtool.phantom.cache import load_cached
from gwtool.rodsim import Command


def resolve_targets(ph, stage: str | None, targets: str | Sequence[str] | None) -> list[str]:
    """Target names of the episode draw: explicit names ("a,b", a list or "all"), else the stage's (data from the phantom)."""
    if targets is None:
        stages = dict(ph.stages)
        if stage is None:
            return list(ph.targets)
        if stage not in stages:
            raise GwtoolError(f"unknown stage {stage!r} (phantom has: {', '.join(stages) or 'none'})", getattr(ph, "id", None))
        names = list(stages[stage])
    elif isinstance(targets, str):
        names = list(ph.targets) if targets == "all" else [t.strip() for t in targets.split(",") if t.strip()]
    else:
        names = [str(t) for t in targets]
    unknown = [t for t in names if t not in ph.targets]
    if unknown:
        raise GwtoolError(
            f"unknown target(s) {', '.join(unknown)} (phantom has: {', '.join(ph.targets)})", getattr(ph, "id", None)
        )
    if not names:
        raise GwtoolError(f"no targets for stage {stage!r}", getattr(ph, "id", None))
    return names


def _make_env(kwargs: dict[str, Any]) -> "GuidewireEnv":
    return GuidewireEnv(**kwargs)


class GuidewireEnv(gym.Env):
    """Guidewire navigation in a phantom with the paper's actions, focus-window state and subgoal rewards."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        phantom: Any = "lad2d",
        stage: str | None = "proximal",
        targets: str | Sequence[str] | None = None,
        device: Any = None,
        seed: int | None = None,
        render_mode: str | None = None,
        max_steps: int | None = None,
        config: EnvConfig | Mapping[str, Any] | None = None,
        backend: Any = None,
        camera: Any = None,
        robot: Any = None,
        setup: Any = None,
        **overrides: Any,
    ) -> None:
        self._init_kwargs = dict(
            phantom=phantom, stage=stage, targets=targets, device=device, seed=seed,
            render_mode=render_mode, max_steps=max_steps, config=config, **overrides,
        )
        # backend: None/"sim" (rodsim) or "robot://HOST:PORT"; camera and robot (RobotConfig) configure a robot.
        # setup: the bench around the wire (a Setup, or a preset name or YAML file), overriding config.setup.
        self._init_kwargs.update({k: v for k, v in (("backend", backend), ("camera", camera), ("robot", robot),
                                                    ("setup", setup)) if v is not None})
        cfg = config if isinstance(config, EnvConfig) else EnvConfig.from_mapping(config)
        if max_steps is not None:
            overrides["max_steps"] = max_steps
        if overrides:
            cfg = cfg.replace(**overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise GwtoolError(f"unknown render_mode {render_mode!r} (supported: rgb_array)")
        self.config = cfg
        self.render_mode = render_mode
        self.phantom = ph = load_cached(phantom)
        # 3D phantoms (a tube tree): the wire moves in 3D and is seen through the phantom's camera.
        self.is_3d = bool(getattr(ph, "is_3d", False))
        self._camera = ph.camera if self.is_3d else None
        self.mm_per_px = float(ph.mm_per_px)
        self.target_names = resolve_targets(ph, stage, targets)
        self.stage = stage
        self.specs = {n: TaskSpec.from_target(n, ph.targets[n], cfg) for n in self.target_names}
        if backend not in (None, "sim") and setup is not None:
            raise GwtoolError("setup= applies only to the simulator backend")
        self.backend = make_backend(backend, ph, device, seed, cfg, camera=camera, robot=robot, setup=setup)
        self.drive = RollerDrive(cfg.advance_mm, cfg.rotate_deg, cfg.max_roller_deg, cfg.initial_rotation_sign)
        self.focus = FocusRenderer(ph.mask, cfg)
        self._overview: OverviewRenderer | None = None
        self._expert = None
        self.action_space = spaces.Discrete(3)
        self.observation_space = spaces.Box(0, 255, (cfg.frame_stack, cfg.obs_size, cfg.obs_size), np.uint8)
        self._seed = seed
        self._seeded = False
        self.sim_errors = 0
        self._discs_key: tuple | None = None
        self._distance_maps: dict[str, np.ndarray] = {}
        self.task = TaskTracker(self.specs[self.target_names[0]], cfg)
        self._frames: deque[np.ndarray] = deque(maxlen=cfg.frame_stack)
        self._steps = 0
        self._done = True
        self._reason = ""
        self._success = False
        self._sim_time = 0.0
        self.tip_trace: list[np.ndarray] = []
        self._refresh()

    # -- construction -------------------------------------------------------------------------
    @property
    def wire(self):
        """The simulator backend's rodsim Wire (None on a robot); assignable, e.g. to wrap it in tests."""
        return getattr(self.backend, "wire", None)

    @wire.setter
    def wire(self, value) -> None:
        self.backend.wire = value

    def __reduce__(self):
        # Pickling rebuilds a fresh environment from the constructor arguments (the wire state is not
        # carried), which is what vector environments and multiprocessing need.
        return (_make_env, (self._init_kwargs,))

    # -- state ----------------------------------------------------------------------------------
    def to_px(self, points_mm) -> np.ndarray:
        """Phantom image pixels (..., 2) of world points in mm: x/mm_per_px, y/mm_per_px in 2D, the camera in 3D."""
        return project_px(points_mm, self._camera, self.mm_per_px)

    def wire_px(self) -> np.ndarray:
        """Wire node positions (n, 2) in phantom pixels (x, y), node 0 proximal."""
        return self.backend.view().wire_px

    def _read_wire(self) -> None:
        self._view = view = self.backend.view()
        self._tip_mm = np.asarray(view.tip_mm, dtype=np.float64).copy()
        self._wire_px = view.wire_px
        self._tip_px = np.asarray(view.tip_px, dtype=np.float64).copy()

    @property
    def task_spec(self) -> TaskSpec:
        """The current episode's target geometry."""
        return self.task.spec

    @property
    def last_frame(self) -> np.ndarray:
        """The newest 84x84 focus-window frame."""
        return self._frames[-1]

    @property
    def tip_px(self) -> np.ndarray:
        return self._tip_px

    def _refresh(self) -> np.ndarray:
        """Read the wire once and draw the newest frame."""
        self._read_wire()
        n = self.task.subgoals_reached
        if self._discs_key != (self.task_spec.name, n):
            # Reached subgoals disappear from the state; the goal is always drawn.
            self._discs = np.vstack([self.task.remaining_subgoals_px, self.task_spec.goal_px[None, :]])
            self._discs_key = (self.task_spec.name, n)
        frame = self.focus.frame(self._wire_px, self._tip_px, self._discs)
        self._frames.append(frame)
        return frame

    def _obs(self) -> np.ndarray:
        return np.stack(self._frames)

    def _info(self, wall_time_s: float = 0.0, step_sim_s: float = 0.0) -> dict[str, Any]:
        view = self._view
        d = self._wire_px[-1] - self._wire_px[-2]
        return {
            "tip_px": self._tip_px.copy(),
            "tip_mm": self._tip_mm.copy(),
            "tip_angle": math.degrees(math.atan2(d[1], d[0])),
            "goal": self.task_spec.name,
            "subgoals_reached": self.task.subgoals_reached,
            "path_distance_px": self.path_distance_px(),
            "max_wall_force": float(view.max_wall_force),
            "stuck": bool(view.stuck),
            "folded": bool(view.folded),
            "terminal_reason": self._reason,
            "sim_time_s": float(step_sim_s),
            "wall_time_s": float(wall_time_s),
            "roller_mm": float(self.drive.roller_mm),
            "roller_deg": float(self.drive.roller_deg),
            "success": self._success,
            "steps": self._steps,
            "episode_sim_time_s": self._sim_time,
            "sim_errors": self.sim_errors,
        }

    def path_distance_px(self) -> float:
        """Path distance from the tip to the goal along the centreline (the phantom's measure).

        Looked up at the tip's pixel in a per-target map of every lumen pixel, computed once with the
        phantom's own (vectorised) query; a tip outside the lumen mask is queried directly.
        """
        name = self.task_spec.name
        m = self._distance_maps.get(name)
        if m is None:
            mask = np.asarray(self.phantom.mask, dtype=bool)
            m = np.full(mask.shape, np.nan, dtype=np.float64)
            ys, xs = np.nonzero(mask)
            m[ys, xs] = self.phantom.distance_to_goal_px(np.stack([xs, ys], axis=1).astype(np.float64), name)
            m = self._distance_maps[name] = m
        x, y = int(round(self._tip_px[0])), int(round(self._tip_px[1]))
        if 0 <= y < m.shape[0] and 0 <= x < m.shape[1] and not math.isnan(m[y, x]):
            return float(m[y, x])
        return float(self.phantom.distance_to_goal_px(self._tip_px, name))

    # -- gymnasium API ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Wire back to the start from the snapshot, goal drawn uniformly from the targets, random initial motion."""
        if seed is None and not self._seeded:
            seed = self._seed
        super().reset(seed=seed)
        self._seeded = True
        options = options or {}
        rng = self.np_random
        name = options.get("target")
        if name is None:
            name = self.target_names[int(rng.integers(len(self.target_names)))]
        elif name not in self.specs:
            if name not in self.phantom.targets:
                raise GwtoolError(f"unknown target {name!r} (phantom has: {', '.join(self.phantom.targets)})", self.phantom.id)
            self.specs[name] = TaskSpec.from_target(name, self.phantom.targets[name], self.config)

        self.task.reset(self.specs[name])
        self.drive.reset()
        cfg = self.config
        n_fwd = int(rng.integers(cfg.init_forward_max + 1)) if options.get("initial_motion", True) else 0
        n_rot = int(rng.integers(cfg.init_rotate_max + 1)) if options.get("initial_motion", True) else 0
        initial = [Command(*self.drive.command(a)) for a in [FORWARD] * n_fwd + [ROTATE] * n_rot]
        if not self.backend.start(initial):
            self.drive.reset()
            if not self.backend.start([]):
                raise GwtoolError(f"cannot bring the wire back to its start position ({self.backend.failure})")
        self._steps = 0
        self._sim_time = 0.0
        self._done = False
        self._reason = ""
        self._success = False
        self._frames.clear()
        frame = self._refresh()
        self.task.mark(self._tip_px)
        while len(self._frames) < cfg.frame_stack:
            self._frames.append(frame)
        self.tip_trace = [self._tip_px.copy()]
        if self._expert is not None:
            self._expert.reset()
        return self._obs(), self._info()

    def step(self, action):
        if self._done:
            raise RuntimeError("GuidewireEnv.step() called after the episode ended; call reset()")
        if not (isinstance(action, (int, np.integer)) and 0 <= action < 3) and not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}: expected 0 (forward), 1 (backward) or 2 (rotate)")

        t0 = time.perf_counter()
        adv, rot = self.drive.command(int(action))
        ok = self.backend.apply(Command(advance_mm=adv, rotate_deg=rot))
        self._steps += 1
        step_sim = self.config.wire.command_duration_s
        self._sim_time += step_sim
        terminated = truncated = False
        if not ok:
            # A physics failure (or a robot's safety stop) ends the episode as truncated: not the agent's
            # fault, not a terminal state.
            self._reason = self.backend.failure
            self.sim_errors += self._reason == SIM_ERROR
            reward = self.config.step_reward
            truncated = True
            self._refresh_safely()
        else:
            self._refresh()
            outcome = self.task.update(self._tip_px)
            reward = outcome.reward
            if outcome.terminated:
                terminated = True
                self._reason = outcome.reason
                self._success = outcome.goal
        if not (terminated or truncated) and self._steps >= self.config.max_steps:
            truncated = True
            self._reason = MAX_STEPS
        self._done = terminated or truncated
        self.tip_trace.append(self._tip_px.copy())
        info = self._info(time.perf_counter() - t0 if self.config.report_wall_time else 0.0, step_sim)
        return self._obs(), float(reward), terminated, truncated, info

    def _refresh_safely(self) -> None:
        try:
            self._refresh()
        except (RuntimeError, ValueError, ArithmeticError):
            self._frames.append(self._frames[-1] if self._frames else np.zeros((self.focus.size,) * 2, np.uint8))

    def render(self):
        """rgb_array: the whole phantom with wire, tip, tip trace, goal, subgoals and terminal signals."""
        if self.render_mode != "rgb_array":
            return None
        return self.overview()

    def overview(self, text: str | None = None) -> np.ndarray:
        """The whole-phantom RGB view of the current state (independent of render_mode)."""
        if self._overview is None:
            self._overview = OverviewRenderer(self.phantom.mask, self.phantom.catheter_path_px)
        s = self.task_spec
        if text is None:
            text = f"{s.name}  step {self._steps}" + (f"  {self._reason}" if self._reason else "")
        return self._overview.frame(
            self._wire_px, self._tip_px, s.goal_px, s.goal_radius_px, s.subgoals_px, self.task.reached,
            s.subgoal_radius_px, s.terminals_px, s.terminal_radius_px, np.asarray(self.tip_trace), text,
        )

    # -- expert ---------------------------------------------------------------------------------------
    def expert_action(self) -> int:
        """The scripted expert's action for the current state (privileged: centreline and tip pose)."""
        if self.wire is None:
            raise GwtoolError("the scripted expert needs the simulator's privileged state; it cannot drive a robot")
        if self._expert is None:
            self._expert = ScriptedExpert(self)
        return self._expert.act()

    def close(self) -> None:
        """Release the backend (a robot's sockets, camera and log)."""
        self.backend.close()
