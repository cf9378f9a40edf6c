"""``larkit live ROBOT``: drive and morph the robot in the browser, and by a control API.

The server runs until Ctrl-C or SIGTERM, then shuts down cleanly (a recording in progress
is saved and its path printed) and exits 130 (interrupted); bad input exits 2.
"""

from __future__ import annotations

import argparse
import secrets
import threading

from ..tolerances import TOL
from .cmd_locomote import add_force_limit_flags


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "live",
        help="drive and morph a robot live in the browser (viser) and through an HTTP JSON API",
        description=(
            "A local web app: drag a goal or a morph target, command an actuator, and watch every step "
            "certified. The control API (docs/live.md) listens on --api-port. Ctrl-C stops and saves a "
            "recording in progress."
        ),
    )
    p.add_argument("robot", help="a built-in robot name or a robot JSON file")
    p.add_argument(
        "--scene",
        help="a built-in scene (see `larkit scenes`) or a scene JSON file: its terrain, obstacles and start "
        "(every step keeps clear of the obstacles)",
    )
    p.add_argument("--terrain", default=None, help="flat | slope:DEG | step:H (as larkit locomote; default flat)")
    p.add_argument("--port", type=int, default=8080, help="the browser page (viser), default 8080")
    p.add_argument("--api-port", type=int, default=8081, help="the HTTP JSON API, default 8081")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface of the API (default 127.0.0.1); a non-local host requires the token printed at start",
    )
    p.add_argument("--rate", type=float, default=30.0, help="control-loop rate, Hz (default 30)")
    p.add_argument("--cost", choices=("formation", "min-rate", "sparse"), default="formation")
    p.add_argument("--speed", type=float, default=0.2, help="centre-of-mass speed, m/s (default 0.2)")
    p.add_argument("--dt", type=float, default=0.1, help="time step of a step, s (default 0.1)")
    p.add_argument(
        "--min-sigma",
        type=float,
        metavar="S",
        default=TOL.sound_sigma,
        help=f"sound guard in every mode (default {TOL.sound_sigma:g}, docs/soundness.md); 0: off",
    )
    add_force_limit_flags(p)
    p.add_argument("--record-dir", default="live-recordings", help="where recordings go (default live-recordings)")
    p.set_defaults(func=run_live)


def run_live(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..live.api import ApiServer, is_local_host
    from ..live.engine import Engine, Settings
    from ..live.loop import LiveLoop
    from ..robot_io import resolve_robot
    from ..runio import sigterm_as_interrupt
    from .cmd_locomote import parse_terrain

    if args.scene is not None and args.terrain is not None:
        raise InputError("--terrain: a scene brings its own terrain; give --scene or --terrain, not both")
    for name in ("port", "api_port"):
        v = getattr(args, name)
        if not 0 <= v <= 65535:
            raise InputError(f"--{name.replace('_', '-')}: expected a port 0..65535, got {v}")
    robot = resolve_robot(args.robot)
    settings = Settings(
        cost=args.cost, speed=args.speed, dt=args.dt, min_sigma=args.min_sigma, force_limits=args.force_limits
    )
    if args.scene is not None:
        from ..scene import resolve_scene

        scene = resolve_scene(args.scene)
        engine = Engine(robot, settings=settings, scene=scene)
    else:
        engine = Engine(robot, parse_terrain(args.terrain or "flat", robot.positions), settings)
    loop = LiveLoop(engine, args.rate, args.record_dir)
    local = is_local_host(args.host)
    token = None if local else secrets.token_urlsafe(16)
    try:
        api = ApiServer(loop, args.host, args.api_port, token)
    except OSError as exc:
        raise InputError(f"--api-port {args.api_port}: cannot listen on {args.host} ({exc.strerror or exc})") from None
    # viser has no authentication hook: the page stays on the loopback interface whatever
    # --host says (reach it from elsewhere through an SSH tunnel); only the API, which
    # checks the token, listens on a non-local host.
    from ..live.ui import LiveUI

    ui = LiveUI(loop, "127.0.0.1", args.port)
    loop.start()
    api.start()
    print(f"larkit live: {robot.name} ({robot.n_vertices} joints, {robot.n_edges} actuators) at {args.rate:g} Hz")
    if engine.scene is not None:
        print(f"  scene:   {engine.scene.name} ({len(engine.obstacles)} obstacles)")
    print(f"  browser: http://127.0.0.1:{ui.port}/")
    print(f"  API:     http://{args.host}:{api.port}/api/state")
    if token is not None:
        print(f"  token:   {token}  (send 'Authorization: Bearer {token}' with every API request)")
    print("  Ctrl-C stops (a recording in progress is saved)", flush=True)
    stopped = threading.Event()
    try:
        with sigterm_as_interrupt():
            while not stopped.wait(3600):
                pass
    except KeyboardInterrupt:
        pass
    saved = loop.stop()
    api.stop()
    ui.stop()
    if saved is not None:
        print(f"larkit live: recording saved to {saved}")
    print("larkit live: stopped", flush=True)
    return 130
