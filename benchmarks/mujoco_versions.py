"""Which MuJoCo releases hold larkit's exported model at rest (why pyproject caps mujoco).

Exports pyramid34's first frame with ``write_mjcf`` (this environment's larkit), then, for
each MuJoCo version named, makes a throwaway venv with only that ``mujoco`` (from PyPI),
holds the model at its ``start`` keyframe for 10 s and prints the largest joint speed and
the centre-of-mass drift: the acceptance test ``test_sim.py::
test_exported_model_loads_from_path_and_stands_still`` (at rest: speed < 1e-6 m/s, drift
< 1 mm), version by version, side by side::

    .venv/bin/python benchmarks/mujoco_versions.py 3.17.0 4.1.0 4.2.0
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import venv
from pathlib import Path

HOLD = """
import sys, warnings, numpy as np, mujoco
model = mujoco.MjModel.from_xml_path(sys.argv[1]); data = mujoco.MjData(model)
mujoco.mj_resetDataKeyframe(model, data, 0)
mujoco.mj_forward(model, data); com0 = data.xpos[1:].mean(axis=0).copy()
finite = True
for _ in range(round(10.0 / model.opt.timestep)):
    mujoco.mj_step(model, data)
    if not np.all(np.isfinite(data.qvel)) or np.abs(data.qvel).max() > 1e6:
        finite = False; break
speed = float(np.abs(data.qvel).max()); drift = float(np.linalg.norm(data.xpos[1:].mean(axis=0) - com0))
print(mujoco.__version__, speed, drift, finite, data.time)
"""


def main(versions: list[str]) -> int:
    import numpy as np

    from larkit.robots import get_robot
    from larkit.sim.mjcf import write_mjcf
    from larkit.trajectory import Trajectory

    robot = get_robot("pyramid34")
    p = robot.positions[None]
    lengths = np.linalg.norm(p[:, robot.edges[:, 0]] - p[:, robot.edges[:, 1]], axis=2)
    held = Trajectory(  # one frame, as test_sim.py's plan() makes it
        positions=p, edges=robot.edges, time=np.zeros(1), min_length=0.3, max_length=3.0, diameter=0.1,
        lengths=lengths, contacts=p[:, :, 2] <= 1e-9, masses=np.ones(robot.n_vertices),
    )  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        xml = write_mjcf(held, Path(tmp) / "robot.xml")
        script = Path(tmp) / "hold.py"
        script.write_text(HOLD)
        print("| mujoco | largest joint speed after 10 s at rest (m/s) | CoM drift (m) | at rest | stopped at t (s) |")
        print("|---|---|---|---|---|")
        for v in versions:
            env = Path(tmp) / f"mj-{v}"
            venv.create(env, with_pip=True)
            py = str(env / "bin" / "python")
            subprocess.run([py, "-m", "pip", "install", "-q", f"mujoco=={v}"], check=True, capture_output=True)
            out = subprocess.run([py, str(script), str(xml)], capture_output=True, text=True, check=True).stdout.split()
            got, speed, drift, finite, t = out[0], float(out[1]), float(out[2]), out[3] == "True", float(out[4])
            rest = "yes" if finite and speed < 1e-6 and drift < 1e-3 else "no" if finite else "no: unstable"
            print(f"| {got} | {speed:.3g} | {drift:.3g} | {rest} | {t:.4f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:] or ["3.17.0", "4.1.0", "4.2.0"]))
