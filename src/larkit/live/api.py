"""The control API: plain HTTP with JSON (``docs/live.md``), served by the standard library.

Each request runs on its own thread (``ThreadingHTTPServer``) and calls one
:class:`~larkit.live.loop.LiveLoop` command. A bad request (unknown path, body not JSON,
a missing or bad field, a value the engine refuses) gets HTTP 400 with one line
``{"error": "..."}``; the loop does not notice. With a token set, every request must carry
it (``Authorization: Bearer TOKEN`` or ``?token=TOKEN``), else HTTP 401.
"""

from __future__ import annotations

import hmac
import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import parse_qs, urlsplit

from ..errors import LarkitError
from .engine import Settings, TargetSpec
from .loop import LiveLoop

__all__ = ["ApiServer", "is_local_host"]

#: A request body larger than this (bytes) is refused: every command is a few numbers.
_MAX_BODY = 1 << 16


def is_local_host(host: str) -> bool:
    """Whether ``host`` binds only the loopback interface."""
    return host in ("127.0.0.1", "localhost", "::1") or host.startswith("127.")


class _BadRequest(Exception):
    pass


def _field(body: dict[str, Any], name: str, default: Any = ...) -> Any:
    if name in body:
        return body[name]
    if default is ...:
        raise _BadRequest(f"missing field {name!r}")
    return default


def _routes(loop: LiveLoop) -> dict[str, Any]:
    e = loop.engine

    def goal(b: dict[str, Any]) -> Any:
        x, y = _field(b, "x"), _field(b, "y")
        loop.command("goal", lambda: e.set_goal(x, y), {"x": x, "y": y})
        return {"goal": e.goal.tolist()}

    def velocity(b: dict[str, Any]) -> Any:
        vx, vy = _field(b, "vx"), _field(b, "vy")
        loop.command("velocity", lambda: e.set_velocity(vx, vy), {"vx": vx, "vy": vy})
        return {"velocity": None if e.velocity is None else e.velocity.tolist()}

    def mode(b: dict[str, Any]) -> Any:
        m = _field(b, "mode")
        loop.command("mode", lambda: e.set_mode(m), {"mode": m})
        return {"mode": e.mode}

    def target(b: dict[str, Any]) -> Any:
        spec = TargetSpec(
            name=_field(b, "name", "cube"),
            center=_field(b, "center", None),
            scale=_field(b, "scale", 1.0),
            yaw_deg=_field(b, "yaw_deg", 0.0),
        )
        loop.command("target", lambda: e.set_target(spec), dict(b))
        return {"target": e.target.name, "points": None if e.target_points is None else len(e.target_points)}

    def actuator(b: dict[str, Any]) -> Any:
        k, L = _field(b, "index"), _field(b, "length")
        loop.command("actuator", lambda: e.set_actuator(k, L), {"index": k, "length": L})
        return {"actuator": list(e.actuator) if e.actuator else None}

    def settings(b: dict[str, Any]) -> Any:
        unknown = set(b) - {"cost", "speed", "dt", "recovery", "min_sigma", "force_limits"}
        if unknown:
            raise _BadRequest(
                f"unknown setting {sorted(unknown)[0]!r} (cost, speed, dt, recovery, min_sigma, force_limits)"
            )
        s = e.settings
        new = Settings(
            b.get("cost", s.cost),
            b.get("speed", s.speed),
            b.get("dt", s.dt),
            b.get("recovery", s.recovery),
            b.get("min_sigma", s.min_sigma),
            b.get("force_limits", s.force_limits),
        )
        loop.command("settings", lambda: e.set_settings(new), dict(b))
        return {"settings": loop.state(positions=False)["settings"]}

    def pause(_: dict[str, Any]) -> Any:
        loop.pause()
        return {"paused": True}

    def resume(_: dict[str, Any]) -> Any:
        loop.resume()
        return {"paused": False}

    def record_start(_: dict[str, Any]) -> Any:
        return {"recording": str(loop.record_start())}

    def record_stop(_: dict[str, Any]) -> Any:
        return {"trajectory": str(loop.record_stop())}

    return {
        "/api/goal": goal,
        "/api/velocity": velocity,
        "/api/mode": mode,
        "/api/target": target,
        "/api/actuator": actuator,
        "/api/settings": settings,
        "/api/pause": pause,
        "/api/resume": resume,
        "/api/record/start": record_start,
        "/api/record/stop": record_stop,
    }


class ApiServer:
    """The HTTP API of a live loop on its own thread.

    Parameters
    ----------
    loop : LiveLoop
    host : str
    port : int
        0 picks a free port (see :attr:`port`).
    token : str or None
        Required on every request when set.
    """

    def __init__(self, loop: LiveLoop, host: str = "127.0.0.1", port: int = 8081, token: str | None = None) -> None:
        routes = _routes(loop)

        class Handler(BaseHTTPRequestHandler):
            server_version = "larkit-live"

            def log_message(self, format: str, *args: Any) -> None:
                pass  # one line per request would drown the terminal at 30 Hz polling

            def _send(self, code: int, payload: Any) -> None:
                data = json.dumps(payload, allow_nan=False).encode()
                self.send_response(code)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(data)

            def _authorised(self) -> bool:
                if token is None:
                    return True
                given = parse_qs(urlsplit(self.path).query).get("token", [""])[0]
                auth = self.headers.get("Authorization", "")
                if auth.startswith("Bearer "):
                    given = auth[7:]
                return hmac.compare_digest(given.encode(), token.encode())

            def do_GET(self) -> None:
                if not self._authorised():
                    return self._send(401, {"error": "missing or wrong token (Authorization: Bearer TOKEN)"})
                path = urlsplit(self.path).path
                if path == "/api/state":
                    return self._send(200, _jsonable(loop.state()))
                if path == "/api/scene":  # static: the scene the engine runs in, as the page draws it
                    return self._send(200, _jsonable(loop.engine.scene_info()))
                return self._send(400 if path.startswith("/api/") else 404, {"error": f"GET {path}: no such endpoint"})

            def do_POST(self) -> None:
                if not self._authorised():
                    return self._send(401, {"error": "missing or wrong token (Authorization: Bearer TOKEN)"})
                path = urlsplit(self.path).path
                fn = routes.get(path)
                try:
                    if fn is None:
                        raise _BadRequest(f"POST {path}: no such endpoint")
                    try:
                        n = int(self.headers.get("Content-Length") or 0)
                    except ValueError:
                        raise _BadRequest("Content-Length is not a number") from None
                    if n < 0 or n > _MAX_BODY:
                        raise _BadRequest(f"a body of {n} bytes (at most {_MAX_BODY})")
                    raw = self.rfile.read(n) if n else b""
                    try:
                        body = json.loads(raw) if raw.strip() else {}
                    except (ValueError, UnicodeDecodeError) as exc:
                        raise _BadRequest(f"body is not JSON ({exc})") from None
                    if not isinstance(body, dict):
                        raise _BadRequest("body must be a JSON object")
                    return self._send(200, _jsonable(fn(body)))
                except (_BadRequest, LarkitError) as exc:
                    return self._send(400, {"error": f"{path}: {str(exc).splitlines()[0]}"})
                except Exception as exc:  # a bug of ours: say so in one line, keep serving and stepping
                    return self._send(500, {"error": f"{path}: internal error {type(exc).__name__}: {exc}"})

        self.httpd = ThreadingHTTPServer((host, port), Handler)
        self.httpd.daemon_threads = True
        self.host = host
        self.port = int(self.httpd.server_address[1])
        self._thread = threading.Thread(target=self.httpd.serve_forever, name="larkit-live-api", daemon=True)

    def start(self) -> ApiServer:
        self._thread.start()
        return self

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


def _jsonable(v: Any) -> Any:
    """Replace non-finite floats by None (JSON has no NaN or Infinity)."""
    if isinstance(v, float):
        return v if v == v and abs(v) != float("inf") else None
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v
