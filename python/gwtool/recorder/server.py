"""The recorder's local HTTP server (standard library only): the page, its JSON API and PNG frames.

API: POST /api/start, POST /api/command {"action": 0|1|2|"forward"|"backward"|"rotate"},
POST /api/abort, POST /api/finish, GET /api/state[?images=1], GET /api/view.png, GET /api/window.png.
POST answers carry the new state with both images inline (data URLs) so a key press costs one round trip.

Only the page this server sent may drive it: every request must name the bound address in `Host`
(a foreign name is a DNS-rebinding attack: some web site's host name pointed at this machine), and
every POST must come from the same origin (`Origin` header, which browsers set on every cross-site
POST and fetch) and carry the per-session token embedded in the page (`X-Gwtool-Token`). Idle
connections are closed after `idle_timeout_s` and at most `max_connections` are served at once
(each holds a thread); more are answered 503 and closed.
"""

from __future__ import annotations

import base64
import errno
import hmac
import ipaddress
import json
import secrets
import socket
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any
from urllib.parse import parse_qs, urlsplit

import cv2
import numpy as np

from gwtool.errors import GwtoolError
from gwtool.recorder.session import RecordingSession, SessionStateError

_STATIC = {"/": ("index.html", "text/html; charset=utf-8"), "/index.html": ("index.html", "text/html; charset=utf-8"),
           "/app.js": ("app.js", "text/javascript; charset=utf-8"), "/style.css": ("style.css", "text/css; charset=utf-8")}
_MAX_BODY = 4096
TOKEN_HEADER = "X-Gwtool-Token"
_TOKEN_SLOT = b"__GWTOOL_TOKEN__"  # in index.html, replaced by the session token when served


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and 'localhost'."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def encode_png(image: np.ndarray) -> bytes:
    """PNG bytes of a grey (H, W) or RGB (H, W, 3) uint8 image."""
    img = np.asarray(image, dtype=np.uint8)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    # fast settings: level 1 with the SUB filter encodes the 480x480 view ~3x faster than the defaults
    params = [cv2.IMWRITE_PNG_COMPRESSION, 1]
    if hasattr(cv2, "IMWRITE_PNG_FILTER"):
        params += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_SUB]
    ok, buf = cv2.imencode(".png", img, params)
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def _data_url(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def static_text(name: str) -> bytes:
    """A file of the page shipped inside the package (gwtool/recorder/static/)."""
    return resources.files("gwtool.recorder").joinpath("static", name).read_bytes()


class _Handler(BaseHTTPRequestHandler):
    server: "RecorderServer"
    protocol_version = "HTTP/1.1"
    # headers and body go out in two writes; with Nagle on, the second waits for the client's delayed
    # ACK (~40 ms), which alone would break the 100 ms key-to-view budget
    disable_nagle_algorithm = True

    def log_message(self, format: str, *args: Any) -> None:  # keep the operator's terminal for progress
        pass

    def setup(self) -> None:
        self.timeout = self.server.idle_timeout_s  # socket timeout: an idle kept-alive connection is closed
        super().setup()

    # ---- who may ask -------------------------------------------------------------------------
    def _refuse(self, message: str) -> None:
        self.close_connection = True
        with self.server.refused_lock:
            self.server.refused += 1
        self._error(HTTPStatus.FORBIDDEN, message)

    def _host_ok(self) -> bool:
        """The Host header names this server (else 403): a foreign name means DNS rebinding."""
        host = self.headers.get("Host")
        if host is None or not self.server.is_own_host(host):
            self._refuse(f"Host {host!r} is not this recorder's address; open {self.server.url}")
            return False
        return True

    def _caller_ok(self) -> bool:
        """A state-changing request comes from this server's own page: same Origin and the session token."""
        origin = self.headers.get("Origin")
        if origin is None or not _same_origin(origin, self.headers.get("Host", "")):
            self._refuse(f"cross-origin request refused (Origin {origin!r}); use the page at {self.server.url}")
            return False
        if not hmac.compare_digest(self.headers.get(TOKEN_HEADER, "").encode(), self.server.token.encode()):
            self._refuse("missing or wrong session token; reload the recorder page")
            return False
        return True

    # ---- plumbing ----------------------------------------------------------------------------
    def _send(self, status: int, body: bytes, content_type: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        # no other site may frame the page (a framed page would carry the token; clicks could be lured)
        self.send_header("X-Frame-Options", "DENY")
        self.send_header("Content-Security-Policy", "frame-ancestors 'none'")
        self.send_header("X-Content-Type-Options", "nosniff")  # an error echoing a Host is JSON, never HTML
        self.end_headers()
        self.wfile.write(body)

    def _json(self, payload: dict[str, Any], status: int = HTTPStatus.OK) -> None:
        self._send(status, json.dumps(payload).encode("utf-8"), "application/json")

    def _error(self, status: int, message: str) -> None:
        self._json({"error": message}, status)

    def _body(self) -> dict[str, Any]:
        try:
            length = int(self.headers.get("Content-Length") or 0)
        except ValueError:
            raise GwtoolError("bad Content-Length") from None
        if length > _MAX_BODY or length < 0:
            raise GwtoolError("request body too large")
        raw = self.rfile.read(length) if length else b""
        if not raw.strip():
            return {}
        try:
            body = json.loads(raw)
        except json.JSONDecodeError:
            raise GwtoolError("request body is not JSON") from None
        if not isinstance(body, dict):
            raise GwtoolError("request body must be a JSON object")
        return body

    def _reply_with_images(self, act) -> None:
        """Run `act` and read state and both frames under the session lock (one consistent snapshot),
        then encode outside it."""
        session = self.server.session
        with session.lock:
            state = act()
            view, window = session.view_rgb(), session.window_gray()
        state["view_png"] = _data_url(encode_png(view))
        state["window_png"] = _data_url(encode_png(window))
        self._json(state)

    # ---- routes ------------------------------------------------------------------------------
    def do_GET(self) -> None:
        if not self._host_ok():
            return
        url = urlsplit(self.path)
        session = self.server.session
        if url.path in _STATIC:
            name, ctype = _STATIC[url.path]
            body = static_text(name)
            if name == "index.html":
                body = body.replace(_TOKEN_SLOT, self.server.token.encode("ascii"))
            self._send(HTTPStatus.OK, body, ctype)
        elif url.path == "/api/state":
            if parse_qs(url.query).get("images", ["0"])[0] not in ("0", ""):
                self._reply_with_images(session.state)
            else:
                self._json(session.state())
        elif url.path == "/api/view.png":
            self._send(HTTPStatus.OK, encode_png(session.view_rgb()), "image/png")
        elif url.path == "/api/window.png":
            self._send(HTTPStatus.OK, encode_png(session.window_gray()), "image/png")
        else:
            self._error(HTTPStatus.NOT_FOUND, f"no such page {url.path}")

    def do_POST(self) -> None:
        if not (self._host_ok() and self._caller_ok()):
            return
        url = urlsplit(self.path)
        session = self.server.session
        try:
            body = self._body()  # always consumed first: the connection is kept alive for the next press
        except GwtoolError as exc:
            self.close_connection = True
            self._error(HTTPStatus.BAD_REQUEST, str(exc))
            return
        routes = {
            "/api/start": session.start,
            "/api/command": lambda: session.command(body.get("action")),
            "/api/abort": session.abort,
            "/api/finish": session.finish,
        }
        if url.path not in routes:
            self._error(HTTPStatus.NOT_FOUND, f"no such endpoint {url.path}")
            return
        try:
            self._reply_with_images(routes[url.path])
        except SessionStateError as exc:
            self._error(HTTPStatus.CONFLICT, str(exc))
        except GwtoolError as exc:
            self._error(HTTPStatus.BAD_REQUEST, str(exc))
        except Exception as exc:  # a simulator failure must reach the page, not kill the connection
            self._error(HTTPStatus.INTERNAL_SERVER_ERROR, f"{exc.__class__.__name__}: {exc}")


def _host_port(authority: str) -> tuple[str, int]:
    """(name, port) of a Host header or URL authority ('[::1]:80' -> ('::1', 80)), port 80 when absent;
    ('', -1) when malformed."""
    if "@" in authority:
        return "", -1
    url = urlsplit("//" + authority.strip())
    try:
        port = url.port
    except ValueError:
        return "", -1
    return url.hostname or "", 80 if port is None else port


def _same_origin(origin: str, host: str) -> bool:
    """`Origin` (http://name[:port]) names the same server as the request's Host header."""
    url = urlsplit(origin.strip())
    return url.scheme == "http" and url.path in ("", "/") and _host_port(url.netloc) == _host_port(host) != ("", -1)


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


class RecorderServer(ThreadingHTTPServer):
    """ThreadingHTTPServer bound to one RecordingSession; the session's lock serialises commands.

    `token` is the per-session secret the page sends with every POST; `client_headers()` gives
    an in-process client (a test, a benchmark) the headers the page sends.
    """

    daemon_threads = True
    request_queue_size = 128  # accept backlog: a burst of connections is queued, not dropped and retried

    def __init__(self, session: RecordingSession, host: str = "127.0.0.1", port: int = 8765,
                 idle_timeout_s: float = 30.0, max_connections: int = 32) -> None:
        self.session = session
        self.idle_timeout_s = float(idle_timeout_s)
        self.token = secrets.token_urlsafe(24)
        self.refused = 0  # requests refused for a foreign Host, Origin or token (reported by `demo record`)
        self.refused_lock = threading.Lock()
        self._slots = threading.BoundedSemaphore(max_connections)
        self.address_family = socket.AF_INET6 if ":" in host else socket.AF_INET
        try:
            super().__init__((host, port), _Handler)
        except OSError as exc:
            raise _bind_error(exc, host, port) from None
        bound = str(self.server_address[0])
        self._wildcard = bound in ("0.0.0.0", "::")
        self._names = {"localhost", bound, host.lower().strip("[]")}
        if not is_loopback(bound):
            self._names |= {socket.gethostname().lower(), socket.getfqdn().lower()}
        self._thread: threading.Thread | None = None

    def is_own_host(self, host_header: str) -> bool:
        """A Host header names this server: its port and one of its names (any IP literal for a wildcard bind)."""
        name, port = _host_port(host_header)
        return port == self.server_address[1] and (name in self._names or (self._wildcard and _is_ip(name)))

    def client_headers(self) -> dict[str, str]:
        """The headers the page sends with each POST (Origin of this server and the session token)."""
        return {"Origin": self.url.rstrip("/"), TOKEN_HEADER: self.token}

    # ---- bounded connections -------------------------------------------------------------------
    def process_request(self, request, client_address) -> None:
        """Serve a connection on its own thread, or refuse it (503) when max_connections are open."""
        if not self._slots.acquire(blocking=False):
            try:
                request.sendall(b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")
            except OSError:
                pass
            self.shutdown_request(request)
            return
        try:
            super().process_request(request, client_address)
        except BaseException:
            self._slots.release()
            raise

    def process_request_thread(self, request, client_address) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._slots.release()

    @property
    def url(self) -> str:
        """The page's address; for a wildcard bind (0.0.0.0, ::) the machine's host name."""
        host, port = self.server_address[:2]
        if host in ("0.0.0.0", "::"):
            host = socket.gethostname()
        host = f"[{host}]" if ":" in str(host) else host
        return f"http://{host}:{port}/"

    def start_background(self) -> "RecorderServer":
        """Serve from a daemon thread (the caller keeps the terminal for progress)."""
        self._thread = threading.Thread(target=self.serve_forever, kwargs={"poll_interval": 0.1}, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and release the port."""
        if self._thread is not None:
            self.shutdown()
            self._thread.join(timeout=5)
        self.server_close()


def check_port(host: str, port: int) -> None:
    """Fail early (before the simulator is built) when `port` on `host` cannot be bound."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as http.server does
            s.bind((host, port))
    except OSError as exc:
        raise _bind_error(exc, host, port) from None


def _bind_error(exc: OSError, host: str, port: int) -> Exception:
    if exc.errno == errno.EADDRINUSE:
        return GwtoolError(f"port {port} on {host} is already in use; try --port {free_port(host, port)}")
    if exc.errno in (errno.EADDRNOTAVAIL, errno.EAFNOSUPPORT, errno.EACCES) or isinstance(exc, socket.gaierror):
        return GwtoolError(f"cannot bind to {host} port {port} ({exc.strerror or exc})")
    return exc


def free_port(host: str = "127.0.0.1", near: int = 8765) -> int:
    """A port that is free right now, preferring the few after `near` (for the port-in-use message)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    for port in [*range(near + 1, min(near + 11, 65536)), 0]:
        with socket.socket(family, socket.SOCK_STREAM) as s:
            try:
                s.bind((host, port))
            except OSError:
                continue
            return int(s.getsockname()[1])
    raise GwtoolError(f"no free port on {host}")
