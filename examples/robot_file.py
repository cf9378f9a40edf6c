"""Write a robot file, read it back, and check it before use."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from larkit.errors import RobotFileError
from larkit.preflight import require_controllable, require_feasible_start
from larkit.robot_io import load_robot, save_robot
from larkit.robots import get_robot

with tempfile.TemporaryDirectory() as tmp:
    path = save_robot(get_robot("octahedron"), Path(tmp) / "octahedron.json")
    robot = load_robot(path)
    require_feasible_start(robot)  # lengths, clearance, ground
    require_controllable(robot)  # infinitesimally rigid (Prop. 2)
    print(f"{path.name}: {robot.n_vertices} vertices, {robot.n_edges} actuators, ready")

    bad = Path(tmp) / "bad.json"
    data = json.loads(path.read_text())
    data["edges"][0] = [0, 9]  # a typo: there is no vertex 9
    bad.write_text(json.dumps(data))
    try:
        load_robot(bad)
    except RobotFileError as exc:
        print(f"as expected: {exc}")
    else:
        raise SystemExit("the bad file loaded")
