"""Render a demonstration episode to an animated GIF: the focus-window frames scaled up, each annotated
with the step, the command that led to it and, on the last frame, how the episode ended."""

from __future__ import annotations

import io
from pathlib import Path

import cv2
import imageio.v3 as iio
import numpy as np

from gwtool.demo.format import DemoEpisode, load_episode
from gwtool.errors import GwtoolError
from gwtool.fileio import atomic_write_bytes
from gwtool.recorder.session import ACTION_NAMES
_BANNER_PX = 40
MAX_SCALE = 16  # 84 px x 16 = 1344 px frames
MAX_FPS = 50.0  # GIF delays are whole centiseconds; 50 fps = 2 cs
MAX_GIF_BYTES = 2**30  # RGB frames held while the GIF is encoded (a 500-step episode at scale 8: 0.7 GiB)


def _check_scale(scale: int) -> None:
    if not 1 <= scale <= MAX_SCALE:
        raise GwtoolError(f"scale must be from 1 to {MAX_SCALE} (got {scale})")


def resolve_episode_path(path: str | Path) -> Path:
    """Accept DIR/episode_00003.npz, DIR/episode_00003 or DIR/3."""
    path = Path(path)
    if path.is_file():
        return path
    candidates = [path.with_name(path.name + ".npz")]
    if path.name.isdigit():
        candidates.append(path.with_name(f"episode_{int(path.name):05d}.npz"))
    for cand in candidates:
        if cand.is_file():
            return cand
    raise GwtoolError("no such demonstration episode", path)


def annotated_frames(episode: DemoEpisode, scale: int = 4) -> list[np.ndarray]:
    """RGB frames (T+1) of the focus window, nearest-neighbour scaled, with a text banner on top."""
    _check_scale(scale)
    n, h, w = episode.frames.shape
    need = n * (h * scale + _BANNER_PX) * w * scale * 3
    if need > MAX_GIF_BYTES:
        raise GwtoolError(f"{n} frames at scale {scale} need {need / 2**30:.1f} GiB of images, over "
                          f"{MAX_GIF_BYTES // 2**30} GiB; use a smaller --scale")
    out = []
    t_total = episode.steps
    for t, frame in enumerate(episode.frames):
        big = cv2.resize(frame, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
        rgb = cv2.cvtColor(big, cv2.COLOR_GRAY2RGB)
        banner = np.zeros((_BANNER_PX, rgb.shape[1], 3), dtype=np.uint8)
        action = "reset" if t == 0 else ACTION_NAMES[int(episode.actions[t - 1])]
        pressed = "" if t == 0 else f"  at {episode.key_times[t - 1]:.1f} s"
        cv2.putText(banner, f"step {t}/{t_total}  {action}{pressed}", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                    (255, 255, 255), 1, cv2.LINE_AA)
        line2 = f"target {episode.target}"
        if t == t_total:
            outcome = "aborted" if episode.aborted else ("success" if episode.success else
                                                         (episode.terminal_reason or "no goal"))
            line2 += f"  -> {outcome}"
        cv2.putText(banner, line2, (6, 34), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 220, 120), 1, cv2.LINE_AA)
        out.append(np.vstack([banner, rgb]))
    return out


def render_gif(episode_path: str | Path, out_path: str | Path, scale: int = 4, fps: float = 8.0) -> Path:
    """Write the episode as a looping GIF (atomically; a bad episode file leaves `out_path` untouched)."""
    if not 0 < fps <= MAX_FPS:  # NaN too
        raise GwtoolError(f"fps must be a number in (0, {MAX_FPS:g}] (got {fps:g})")
    _check_scale(scale)
    out_path = Path(out_path)
    if out_path.is_dir():
        raise GwtoolError("output is a folder; give the GIF's file name", out_path)
    episode = load_episode(resolve_episode_path(episode_path))
    frames = annotated_frames(episode, scale)
    buf = io.BytesIO()
    iio.imwrite(buf, np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)
    atomic_write_bytes(out_path, buf.getvalue())
    return out_path
