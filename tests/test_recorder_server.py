"""The recorder's HTTP API driven directly (start, command, state, abort, finish, frames as PNG), its
binding rules (loopback only unless asked, port in use) and `gwtool demo record` end to end."""

from __future__ import annotations

import base64
import json
import os
import re
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from gwtool.cli.main import app
from gwtool.demo.format import episode_paths, load_episode
from gwtool.errors import GwtoolError
from gwtool.recorder.server import RecorderServer, check_port, is_loopback
from gwtool.recorder.session import RecordingSession
from conftest import subprocess_env

TARGETS = ["prox-main", "prox-side"]
MAX_STEPS = 5
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def env():
    from gwtool.env import GuidewireEnv

    e = GuidewireEnv(phantom="lad2d", targets=TARGETS, seed=0, render_mode="rgb_array", max_steps=MAX_STEPS)
    yield e
    e.close()


@pytest.fixture()
def served(env, tmp_path):
    session = RecordingSession(env, tmp_path / "demos", TARGETS, episodes_per_target=1, operator="op", seed=1)
    server = RecorderServer(session, port=0).start_background()
    yield session, server
    server.stop()


def _call(server, path, body=None, method=None, headers=None):
    """A request as the recorder page sends it (its Origin and session token), `headers` overriding."""
    data = None if body is None and method != "POST" else json.dumps(body or {}).encode()
    sent = {"Content-Type": "application/json", **server.client_headers(), **(headers or {})}
    req = urllib.request.Request(server.url + path.lstrip("/"), data=data, method=method or ("POST" if data else "GET"),
                                 headers={k: v for k, v in sent.items() if v is not None})
    try:
        with urllib.request.urlopen(req, timeout=30) as res:
            return res.status, res.headers.get("Content-Type"), res.read()
    except urllib.error.HTTPError as err:
        return err.code, err.headers.get("Content-Type"), err.read()


def _json(server, path, body=None, method=None):
    status, _, raw = _call(server, path, body, method)
    return status, json.loads(raw)


def page_headers(url: str) -> dict[str, str]:
    """What the recorder page at `url` sends with each POST: its Origin and the token embedded in it."""
    with urllib.request.urlopen(url, timeout=30) as res:
        token = re.search(r'name="gwtool-token" content="([^"]+)"', res.read().decode()).group(1)
    return {"Origin": url.rstrip("/"), "X-Gwtool-Token": token}


def _png(data_url_or_bytes) -> np.ndarray:
    raw = data_url_or_bytes
    if isinstance(raw, str):
        raw = base64.b64decode(raw.split(",", 1)[1])
    return cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_UNCHANGED)


def test_api_start_command_state_finish(served, env):
    session, server = served
    status, st = _json(server, "/api/state")
    assert status == 200 and st["status"] == "ready" and st["target"] == "prox-main" and "view_png" not in st

    status, st = _json(server, "/api/start", method="POST")
    assert status == 200 and st["status"] == "running" and st["step"] == 0
    window0 = _png(st["window_png"])
    np.testing.assert_array_equal(window0, env.last_frame)
    view0 = _png(st["view_png"])
    assert view0.shape == env.render().shape

    status, st = _json(server, "/api/command", {"action": "forward"})
    assert (status, st["step"], st["last_command"]) == (200, 1, "forward")
    status, st = _json(server, "/api/command", {"action": 2})
    assert (st["step"], st["last_command"]) == (2, "rotate")
    assert not np.array_equal(_png(st["view_png"]), view0)  # the wire moved in the phantom view
    np.testing.assert_allclose(st["tip_px"], env.tip_px, atol=1e-6)

    status, ctype, raw = _call(server, "/api/window.png")
    assert status == 200 and ctype == "image/png"
    np.testing.assert_array_equal(_png(raw), env.last_frame)
    status, ctype, raw = _call(server, "/api/view.png")
    assert ctype == "image/png" and cv2.cvtColor(_png(raw), cv2.COLOR_BGR2RGB).tolist() == env.render().tolist()

    for _ in range(MAX_STEPS - 2):
        status, st = _json(server, "/api/command", {"action": "backward"})
    assert st["status"] == "ready" and st["target"] == "prox-side"
    assert st["last_result"]["file"] == "episode_00001.npz" and st["last_result"]["steps"] == MAX_STEPS
    ep = load_episode(session.out_dir / "episode_00001.npz")
    assert ep.actions.tolist() == [0, 2, 1, 1, 1] and ep.operator == "op" and ep.target == "prox-main"
    assert st["progress"] == {"prox-main": [1, 1], "prox-side": [0, 1]}

    _json(server, "/api/start", method="POST")
    _json(server, "/api/command", {"action": 0})
    status, st = _json(server, "/api/abort", method="POST")
    assert st["status"] == "ready" and st["last_result"]["aborted"]
    assert load_episode(session.out_dir / "aborted" / "episode_00002.npz").aborted

    status, st = _json(server, "/api/finish", method="POST")
    assert status == 200 and st["status"] == "finished" and session.finished.is_set()
    status, st = _json(server, "/api/start", method="POST")
    assert status == 409 and "finished" in st["error"]
    assert [p.name for p in episode_paths(session.out_dir)] == ["episode_00001.npz"]


def test_api_rejects_bad_requests(served):
    session, server = served
    status, st = _json(server, "/api/command", {"action": 0})
    assert status == 409 and "no episode is running" in st["error"]
    _json(server, "/api/start", method="POST")
    status, st = _json(server, "/api/command", {"action": "jump"})
    assert status == 400 and "unknown action" in st["error"]
    status, _, raw = _call(server, "/api/command", method="POST")
    assert status == 400
    req = urllib.request.Request(server.url + "api/command", data=b"{not json", method="POST",
                                 headers=server.client_headers())
    try:
        urllib.request.urlopen(req, timeout=10)
        raise AssertionError("malformed body accepted")
    except urllib.error.HTTPError as err:
        assert err.code == 400 and "not JSON" in json.loads(err.read())["error"]
    assert _json(server, "/api/state")[1]["step"] == 0  # nothing was applied
    assert _call(server, "/api/nothing")[0] == 404
    status, ctype, raw = _call(server, "/")
    assert status == 200 and b"focus window" in raw.lower() and "text/html" in ctype
    assert _call(server, "/app.js")[0] == 200 and _call(server, "/style.css")[0] == 200


def test_port_in_use_names_a_free_one(served):
    _, server = served
    host, port = server.server_address[:2]
    with pytest.raises(GwtoolError, match=rf"port {port} on 127.0.0.1 is already in use; try --port \d+"):
        check_port(host, port)
    with pytest.raises(GwtoolError) as exc:
        RecorderServer(server.session, host=host, port=port)
    suggested = int(re.search(r"--port (\d+)", str(exc.value)).group(1))
    check_port(host, suggested)  # the suggestion is really free


def test_loopback_only_unless_asked(tmp_path):
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5")
    res = CliRunner().invoke(app, ["demo", "record", "--host", "0.0.0.0", "-o", str(tmp_path / "d")])
    assert res.exit_code == 2 and "--allow-remote" in res.output
    assert not (tmp_path / "d").exists()


def test_cli_port_in_use_and_unknown_target(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        res = CliRunner().invoke(app, ["demo", "record", "--port", str(port), "-o", str(tmp_path / "d")])
    assert res.exit_code == 2 and f"port {port} on 127.0.0.1 is already in use; try --port" in res.output
    res = CliRunner().invoke(app, ["demo", "record", "--port", "0", "--targets", "prox-main,nowhere",
                                   "-o", str(tmp_path / "d")])
    assert res.exit_code == 2 and "unknown target" in res.output and "prox-side" in res.output
    res = CliRunner().invoke(app, ["demo", "record", "--port", "0", "--episodes", "0", "-o", str(tmp_path / "d")])
    assert res.exit_code == 2 and "--episodes must be at least 1" in res.output
    assert not (tmp_path / "d").exists()


def test_cli_record_end_to_end(tmp_path):
    """`gwtool demo record` as a user runs it: prints the address, records until the quota, exits 0."""
    out = tmp_path / "demos"
    cmd = [sys.executable, "-m", "gwtool", "demo", "record", "--phantom", "lad2d", "--targets", "prox-side",
           "--episodes", "1", "-o", str(out), "--port", "0", "--operator", "cli-op", "--seed", "4", "--max-steps", "3"]
    env = subprocess_env(COLUMNS="200")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=tmp_path)
    try:
        lines = []
        url = None
        deadline = time.time() + 60
        while url is None and time.time() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            m = re.search(r"(http://127\.0\.0\.1:\d+/)", line)
            url = m.group(1) if m else None
        assert url, "".join(lines)

        headers = page_headers(url)

        def post(path, body=None):
            req = urllib.request.Request(url + path, data=json.dumps(body or {}).encode(), method="POST",
                                         headers=headers)
            with urllib.request.urlopen(req, timeout=30) as res:
                return json.loads(res.read())

        st = post("api/start")
        assert st["target"] == "prox-side"
        post("api/command", {"action": "forward"})
        st = post("api/abort")
        post("api/start")
        for _ in range(3):
            st = post("api/command", {"action": "rotate"})
            if st["status"] != "running":
                break
        assert st["status"] == "finished"
        rest, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    output = "".join(lines) + rest
    assert proc.returncode == 0, output
    assert "episode     1 prox-side: aborted in 1 steps" in output
    assert "episode     2 prox-side: ended (max_steps) in 3 steps" in output and "[prox-side 1/1]" in output
    assert "recorded 1 episodes (1 aborted)" in output
    ep = load_episode(out / "episode_00002.npz")
    assert ep.operator == "cli-op" and ep.seed == 5 and ep.actions.tolist() == [2, 2, 2]
    assert ep.truncated and ep.terminal_reason == "max_steps"


def test_cli_remote_bind_needs_the_flag_and_warns(tmp_path):
    cmd = [sys.executable, "-m", "gwtool", "demo", "record", "--targets", "prox-main", "--episodes", "1",
           "-o", str(tmp_path / "d"), "--port", "0", "--host", "0.0.0.0", "--allow-remote"]
    env = subprocess_env(COLUMNS="200")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=tmp_path)
    try:
        lines = []
        port = None
        deadline = time.time() + 60
        while port is None and time.time() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            m = re.search(r"recorder page: http://[^:/]+:(\d+)/", line)
            port = int(m.group(1)) if m else None
        assert port, "".join(lines)
        assert any("warning:" in ln and "reachable from other machines" in ln for ln in lines), "".join(lines)
        url = f"http://127.0.0.1:{port}/"
        req = urllib.request.Request(url + "api/finish", data=b"{}", method="POST", headers=page_headers(url))
        with urllib.request.urlopen(req, timeout=30) as res:
            assert json.loads(res.read())["status"] == "finished"
        rest, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, "".join(lines) + rest
    assert "recorded 0 episodes (0 aborted)" in rest
