"""`gwtool robot sim | ping | command | log` and `gwtool camera register | track`: thin wrappers over
gwtool.robot and gwtool.camera, for running the virtual robot and checking a lab's robot and camera setup."""

from __future__ import annotations

import statistics
import time
from collections import Counter
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from gwtool.errors import GwtoolError
from gwtool.fileio import atomic_write_bytes, atomic_write_text

robot_app = typer.Typer(help="The robot protocol: a virtual robot, and checks of a real one.", no_args_is_help=True)
camera_app = typer.Typer(help="The camera: register it to a phantom, track the wire's tip.", no_args_is_help=True)


@robot_app.command("sim")
def sim(
    phantom: str = typer.Option("lad2d", help="Bundled phantom name or a folder with phantom.yaml."),
    host: str = typer.Option("127.0.0.1", help="Address to listen on (127.0.0.1: this machine only)."),
    port: int = typer.Option(5005, help="UDP port for commands; the TCP port of the same number serves them and frames."),
    seed: int = typer.Option(0, help="Seed of the camera noise."),
    device: Optional[str] = typer.Option(None, help="Device preset name or YAML file (default: the bundled default wire)."),
    drop_rate: float = typer.Option(0.0, min=0.0, max=0.9, help="Fraction of UDP requests ignored (a lossy link)."),
    seconds: Optional[float] = typer.Option(None, help="Stop after this many seconds (default: until Ctrl-C)."),
) -> None:
    """Run a virtual robot: the simulated wire behind the robot protocol, with a camera filming the phantom."""
    from gwtool.phantom.cache import load_cached
    from gwtool.robot.virtual import VirtualRobot, VirtualRobotConfig

    robot = VirtualRobot(load_cached(phantom), device=device, seed=seed, host=host, port=port,
                         config=VirtualRobotConfig(drop_rate=drop_rate))
    typer.echo(f"virtual robot on {robot.url} (UDP) and robot+tcp://{robot.host}:{robot.port}; camera stream "
               f"gwcam://{robot.host}:{robot.port}; phantom {robot.phantom.id}. Ctrl-C stops.")
    robot.start()
    t0 = time.monotonic()
    try:
        while seconds is None or time.monotonic() - t0 < seconds:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        robot.stop()
    typer.echo(f"stopped after {robot.commands} moves ({robot.malformed} malformed requests rejected)")


@robot_app.command("ping")
def ping(
    url: str = typer.Argument(..., help="robot://HOST:PORT (UDP) or robot+tcp://HOST:PORT."),
    count: int = typer.Option(5, min=1, max=1000, help="STATUS requests to send."),
    timeout: float = typer.Option(0.5, help="Seconds to wait for each reply before resending."),
) -> None:
    """Ask the robot for its status and report round-trip times; exit 2 with a clear line if it stays silent."""
    from gwtool.robot.client import RobotClient

    with RobotClient(url, timeout_s=timeout) as client:
        times = [client.ping() * 1e3 for _ in range(count)]
        st = client.last_status
    typer.echo(f"{url}: {count} replies, round trip median {statistics.median(times):.2f} ms, max {max(times):.2f} ms")
    typer.echo(_status_line(st))


@robot_app.command("command")
def command(
    url: str = typer.Argument(..., help="robot://HOST:PORT (UDP) or robot+tcp://HOST:PORT."),
    kind: str = typer.Argument(..., help="advance | retract | rotate | stop | reset | clamp | release | status"),
    value: Optional[float] = typer.Argument(None, help="Distance in mm (advance/retract) or angle in degrees (rotate)."),
    timeout: float = typer.Option(0.5, help="Seconds to wait for the reply before resending."),
) -> None:
    """Send one command and print the robot's status (a lab's first test of its drive)."""
    from gwtool.robot import protocol as P
    from gwtool.robot.client import RobotClient

    names = {k.name.lower(): k for k in P.REQUESTS if k != P.Kind.FRAME}
    k = names.get(kind.lower())
    if k is None:
        raise GwtoolError(f"unknown command {kind!r} (one of {', '.join(names)})")
    if (k in P.MOVES) != (value is not None):
        raise GwtoolError(f"{kind} {'needs' if k in P.MOVES else 'takes no'} value")
    with RobotClient(url, timeout_s=timeout) as client:
        st = client.checked(k, value, timeout_s=client.reset_timeout_s if k == P.Kind.RESET else None)
    typer.echo(_status_line(st))


@robot_app.command("log")
def log_cmd(path: Path = typer.Argument(..., help="A robot log CSV (its .json sidecar beside it).")) -> None:
    """Validate a robot log (the calibration input) and summarise it."""
    from gwtool.robot.log import read_log

    log = read_log(path)
    eps = log.episodes()
    status = Counter(r.status for r in log.rows)
    commands = Counter(r.command for r in log.rows if r.command)
    typer.echo(f"{path}: valid, {len(log.rows)} rows, {len(eps)} episodes with motion, commands "
               f"{dict(commands)}, status {dict(status)}; {log.meta.mm_per_px:g} mm/px, deadband {log.meta.deadband_px:g} px, "
               f"phantom {log.meta.phantom or '?'}")


def _status_line(st) -> str:
    from gwtool.robot import protocol as P

    flags = [f.name.lower() for f in P.StatusFlag if st.flags & f]
    force = "not measured" if st.force_n != st.force_n else f"{st.force_n:.3f} N"
    return (f"status: {'/'.join(flags) or '-'}, error {P.ERROR_TEXT[st.error]}, {st.commands} moves, inserted "
            f"{st.inserted_mm:.2f} mm, roll {st.roll_deg:.1f} deg, force {force}")


def _points(text: str | None, what: str):
    if text is None:
        return None
    try:
        pts = [tuple(float(v) for v in p.split(",")) for p in text.split(";") if p.strip()]
    except ValueError:
        pts = []
    if len(pts) < 4 or any(len(p) != 2 for p in pts):
        raise GwtoolError(f"--{what} wants at least four points 'x,y;x,y;x,y;x,y', got {text!r}")
    return pts


@camera_app.command("register")
def register_cmd(
    phantom: str = typer.Option("lad2d", help="Bundled phantom name or a folder with phantom.yaml."),
    camera: str = typer.Option("robot", help="Camera index, video file, image folder, gwcam://HOST:PORT or 'robot'."),
    robot: Optional[str] = typer.Option(None, help="robot://HOST:PORT (for --camera robot)."),
    points: Optional[str] = typer.Option(None, help="Four or more camera points 'x,y;x,y;...' (else automatic ORB)."),
    phantom_points: Optional[str] = typer.Option(None, help="The same points in the phantom image 'x,y;...'."),
    out: Path = typer.Option(Path("registration.yaml"), "-o", "--out", help="Registration file to write."),
) -> None:
    """Register the camera to the phantom (marked points or ORB features) and write registration.yaml + a check image."""
    import cv2

    from gwtool.camera.registration import Registration
    from gwtool.camera.source import open_source
    from gwtool.phantom.cache import load_cached
    from gwtool.env.render import lumen_edges

    ph = load_cached(phantom)
    source = open_source(camera, robot)
    try:
        frame = source.read()
    finally:
        source.close()
    cam_pts, ph_pts = _points(points, "points"), _points(phantom_points, "phantom-points")
    if (cam_pts is None) != (ph_pts is None):
        raise GwtoolError("--points and --phantom-points go together")
    h, w = frame.shape[:2]
    reg = Registration.from_points(cam_pts, ph_pts, (w, h), ph) if cam_pts else Registration.auto(frame, ph)
    reg.save(out)
    # Check image: the phantom's lumen edges drawn onto the camera frame through the registration.
    ys, xs = np.nonzero(lumen_edges(ph.mask))
    cam = np.round(reg.to_camera(np.stack([xs, ys], 1).astype(float))).astype(int)
    keep = (cam[:, 0] >= 0) & (cam[:, 0] < w) & (cam[:, 1] >= 0) & (cam[:, 1] < h)
    check = frame.copy()
    check[cam[keep, 1], cam[keep, 0]] = (0, 255, 0)
    ok, png = cv2.imencode(".png", check)
    atomic_write_bytes(out.with_suffix(".png"), png.tobytes())
    typer.echo(f"registered {reg.method} ({reg.inliers} points, rms {reg.rms_px:.2f} px, "
               f"{reg.camera_px_per_phantom_px():.3f} camera px per phantom px); wrote {out} and {out.with_suffix('.png')}")


@camera_app.command("track")
def track_cmd(
    registration: Path = typer.Argument(..., help="registration.yaml from `gwtool camera register`."),
    phantom: str = typer.Option("lad2d", help="Bundled phantom name or a folder with phantom.yaml."),
    camera: str = typer.Option("robot", help="Camera index, video file, image folder, gwcam://HOST:PORT or 'robot'."),
    robot: Optional[str] = typer.Option(None, help="robot://HOST:PORT (for --camera robot)."),
    frames: int = typer.Option(1, min=1, max=100000, help="Frames to track."),
    background: Optional[Path] = typer.Option(None, help="Image with the wire retracted into the catheter (default: the first frame)."),
    out: Path = typer.Option(Path("out/track"), "-o", "--out", help="Folder for tips.csv and the last frame's pictures."),
) -> None:
    """Track the tip in `frames` frames against a background with the wire retracted (--background, else the first frame)."""
    import cv2

    from gwtool.camera.registration import Registration
    from gwtool.camera.source import open_source, read_frame
    from gwtool.camera.tracker import TipTracker
    from gwtool.env.config import EnvConfig
    from gwtool.phantom.cache import load_cached
    from gwtool.env.render import FocusRenderer

    ph = load_cached(phantom)
    reg = Registration.load(registration)
    reg.check_phantom(ph, registration)
    tracker = TipTracker(ph, reg)
    source = open_source(camera, robot)
    lines = ["frame,ok,tip_x_px,tip_y_px,folded,reason"]
    try:
        tracker.reset(read_frame(background) if background is not None else source.read())
        for i in range(frames):
            frame = source.read()
            t = tracker.track(frame)
            lines.append(f"{i + 1},{int(t.ok)},{t.tip_px[0]:.3f},{t.tip_px[1]:.3f},{int(t.folded)},{t.reason}")
    finally:
        source.close()
    atomic_write_text(out / "tips.csv", "\n".join(lines) + "\n")
    if t.ok:
        window = FocusRenderer(ph.mask, EnvConfig()).frame(np.vstack([ph.catheter_path_px, t.wire_px]), t.tip_px)
        atomic_write_bytes(out / "window.png", cv2.imencode(".png", window)[1].tobytes())
        view = frame.copy()
        c = reg.to_camera(t.tip_px[None])[0]
        cv2.circle(view, (int(round(c[0])), int(round(c[1]))), 6, (255, 160, 0), 1, cv2.LINE_AA)
        atomic_write_bytes(out / "frame.png", cv2.imencode(".png", view)[1].tobytes())
    typer.echo(f"tracked {frames} frame(s); last: " + (f"tip ({t.tip_px[0]:.1f}, {t.tip_px[1]:.1f}) px" if t.ok
               else f"lost ({t.reason})") + f"; wrote {out / 'tips.csv'}")


def register(app, phantom_app=None, demo_app=None, stats_app=None) -> None:
    app.add_typer(robot_app, name="robot")
    app.add_typer(camera_app, name="camera")
