"""GuidewireEnv on a robot: commands over the robot protocol, the tip from the camera, safety stops, a log.

`gymnasium.make("gwtool/Guidewire-v0", backend="robot://HOST:PORT", camera=..., robot={...})` builds this
backend; the env's task, reward and focus-window code is the simulator's. Per command: the safety guard
checks the travel range and paces the rate, the robot carries the command out and answers its status,
the camera's next frame goes through the tip tracker, and the command and the tip are logged (gwtool.robot.log,
the input of `gwtool calibrate`). A refused command, a robot error or a lost tip sends STOP and ends the
episode as truncated with terminal_reason safety_stop / robot_error / tracker_lost.
"""

from __future__ import annotations

import time
from typing import Any, Sequence

import numpy as np

from gwtool.camera.registration import Registration
from gwtool.camera.source import open_source
from gwtool.camera.tracker import TipTracker, Track, _mm_per_px
from gwtool.env.backend import WireView
from gwtool.errors import GwtoolError
from gwtool.robot import protocol as P
from gwtool.robot.client import RobotClient, RobotError, RobotTimeout
from gwtool.robot.config import RobotConfig
from gwtool.robot.log import LogMeta, RobotLogWriter
from gwtool.robot.safety import SafetyGuard

SAFETY_STOP = "safety_stop"
ROBOT_ERROR = "robot_error"
TRACKER_LOST = "tracker_lost"


class RobotBackend:
    """A robot at `url` seen through `camera` (see gwtool.camera.source.open_source; None = the robot's stream)."""

    def __init__(self, url: str, phantom, camera: Any = None, config: Any = None, env_config: Any = None) -> None:
        self.config = cfg = RobotConfig.from_any(config)
        self.url = url
        self.phantom = phantom
        self.is_3d = bool(getattr(phantom, "is_3d", False))
        self.mm_per_px = float(phantom.mm_per_px)
        self.failure = ""
        self.detail = ""  # what the last failure was, in words
        self.client = RobotClient(url, cfg.timeout_s, cfg.retries, cfg.reset_timeout_s)
        self._status = self.client.status()  # RobotTimeout (one clear line) when nothing answers
        self.source = open_source(camera, url)
        self._reset_robot()
        frame = self._frame()
        if cfg.registration == "auto":
            self.registration = Registration.auto(frame, phantom)
        else:
            self.registration = Registration.load(cfg.registration)
            self.registration.check_phantom(phantom, cfg.registration)
        h, w = frame.shape[:2]
        if self.registration.camera_size != (w, h):
            raise GwtoolError(f"registration is for {self.registration.camera_size} px camera frames, the camera gives "
                              f"{(w, h)}", cfg.registration)
        self.tracker = TipTracker(phantom, self.registration, cfg.tracker)
        self.tracker.reset(frame)
        self.guard = SafetyGuard(cfg.safety)
        self.zone_of = phantom.zone_of
        self._catheter = np.asarray(phantom.catheter_path_px, np.float64).reshape(-1, 2)
        self.log: RobotLogWriter | None = None
        if cfg.log:
            ec = env_config
            meta = LogMeta(mm_per_px=self.tracker_mm_per_px(), deadband_px=cfg.tracker.deadband_px,
                           camera_mm_per_px=self.tracker_mm_per_px() / self.registration.camera_px_per_phantom_px(),
                           advance_mm=getattr(ec, "advance_mm", 0.4), rotate_deg=getattr(ec, "rotate_deg", 33.0),
                           phantom=str(phantom.id), phantom_hash=str(getattr(phantom, "hash", "")), robot=str(url),
                           created=time.strftime("%Y-%m-%dT%H:%M:%S"))
            self.log = RobotLogWriter(cfg.log, meta)
        self._step = 0
        self.last_track = track = self.tracker.track(frame)
        if not track.ok:
            raise GwtoolError(f"the tracker cannot find the wire at the start position ({track.reason})")
        self._view = self._make_view(track)

    def tracker_mm_per_px(self) -> float:
        """mm per phantom px of the logged coordinates (3D phantoms: the camera's scale at the ostium)."""
        return _mm_per_px(self.phantom)

    # -- the Backend interface -------------------------------------------------------------------------
    def start(self, commands: Sequence[Any]) -> bool:
        self.failure = self.detail = ""
        self._reset_robot()
        frame = self._frame()
        self.tracker.reset(frame)
        track = self.tracker.track(frame)
        self._step = 0
        if self.log is not None:
            self.log.start_episode()
        if not track.ok:
            return self._fail(TRACKER_LOST, track.reason, "", "start")
        self._view = self._make_view(track)
        self._log("", track.tip_px, "ok", "start")
        return all(self._move(c, "init") for c in commands)

    def apply(self, command: Any) -> bool:
        return self._move(command, "agent")

    def view(self) -> WireView:
        return self._view

    def close(self) -> None:
        if self.log is not None:
            self.log.close()
        self.source.close()
        self.client.close()

    # -- internals ----------------------------------------------------------------------------------------
    def _reset_robot(self) -> None:
        """RESET (clears a latched STOP) and CLAMP; RobotError/RobotTimeout propagate: the robot must answer."""
        self._status = self.client.reset()
        if not self._status.flags & P.StatusFlag.CLAMPED:
            self._status = self.client.clamp()

    def _frame(self) -> np.ndarray:
        if self.config.camera_settle_s:
            time.sleep(self.config.camera_settle_s)
        return self.source.read()

    def _move(self, command: Any, phase: str) -> bool:
        adv, rot = float(command.advance_mm), float(command.rotate_deg)
        letter = "R" if rot else ("F" if adv >= 0 else "B")
        self._step += 1
        refusal = "" if rot else self.guard.refusal(adv, self._status.inserted_mm)
        if refusal:
            self._stop()
            return self._fail(SAFETY_STOP, refusal, letter, phase)
        self.guard.pace()
        try:
            status = self.client.move(adv, rot)
        except RobotTimeout as exc:
            return self._fail(ROBOT_ERROR, str(exc), letter, phase)
        self._status = status
        if not status.ok:
            self._stop()
            return self._fail(ROBOT_ERROR, P.ERROR_TEXT[status.error], letter, phase)
        self.last_track = track = self.tracker.track(self._frame())
        if not track.ok:
            self._stop()
            return self._fail(TRACKER_LOST, track.reason, letter, phase)
        self._view = self._make_view(track)
        self._log(letter, track.tip_px, "ok", phase)
        return True

    def _stop(self) -> None:
        try:
            self.client.stop()
        except RobotError:
            pass  # the failure being reported matters more; the next RESET must succeed or raise

    def _fail(self, reason: str, detail: str, letter: str, phase: str) -> bool:
        self.failure, self.detail = reason, detail
        status = {SAFETY_STOP: "safety_stop", ROBOT_ERROR: "robot_error", TRACKER_LOST: "lost"}[reason]
        self._log(letter, None, status, phase)
        return False

    def _log(self, letter: str, tip_px, status: str, phase: str) -> None:
        if self.log is None:
            return
        zone = self.zone_of(tip_px) if tip_px is not None else None
        self.log.row(self._step, letter, tip_px, status, phase, zone or "")

    def _make_view(self, track: Track) -> WireView:
        # The wire is drawn as in the simulator: along the catheter up to the ostium, then as tracked.
        wire_px = np.vstack([self._catheter, track.wire_px])
        tip = track.tip_px.copy()
        tip_mm = np.array([*(tip * self.mm_per_px), 0.0]) if not self.is_3d else np.full(3, np.nan)
        return WireView(tip_px=tip, wire_px=wire_px, tip_mm=tip_mm, max_wall_force=float(self._status.force_n),
                        stuck=self._status.stuck, folded=track.folded)
