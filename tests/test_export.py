"""``larkit export``: actuator commands as CSV/JSON, with the limit check."""

from __future__ import annotations

import csv
import dataclasses
import json

import numpy as np
import pytest

from larkit.cli import main
from larkit.errors import InputError
from larkit.outputs._synthetic import synthetic_trajectory
from larkit.outputs.export import actuator_commands, describe_violations, export_commands
from larkit.tolerances import TOL
from larkit.trajectory import Trajectory, load_trajectory, save_trajectory

FIELDS = {f.name for f in dataclasses.fields(Trajectory)}


def save(d: dict, path):
    save_trajectory(Trajectory(**{k: v for k, v in d.items() if k in FIELDS}), path)
    return path


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.mark.parametrize("task", ["locomotion", "morph"])
def test_csv_columns_rows_and_values(tmp_path, task):
    d = synthetic_trajectory(task, n_frames=25)
    traj = load_trajectory(save(d, tmp_path / "t.npz"))
    table = export_commands(traj, tmp_path / "c.csv")
    assert table.ok
    header, data = read_csv(tmp_path / "c.csv")
    m = traj.n_edges
    assert header == ["time"] + [f"L_{j}" for j in range(m)] + [f"Ldot_{j}" for j in range(m)]
    assert data.shape == (25, 1 + 2 * m)
    np.testing.assert_allclose(data[:, 0], traj.time, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(data[:, 1 : m + 1], traj.lengths, rtol=1e-9)
    np.testing.assert_allclose(data[:, m + 1 :], traj.length_rates, rtol=1e-9, atol=1e-12)
    assert np.all(data[-1, m + 1 :] == 0)  # the last row commands nothing
    assert not list(tmp_path.glob(".c.csv.*"))  # the atomic write left no temporary behind


def test_json_metadata_and_arrays(tmp_path):
    d = synthetic_trajectory("morph", n_frames=12)
    export_commands(d, tmp_path / "c.json")
    doc = json.loads((tmp_path / "c.json").read_text())
    assert doc["format"] == "larkit-actuator-commands" and doc["version"] == 1
    assert (doc["n_actuators"], doc["n_frames"]) == (12, 12)
    assert doc["edges"] == d["edges"].tolist()
    assert doc["units"] == {"time": "s", "lengths": "m", "length_rates": "m/s"}
    assert doc["limits"] == {"min_length": 0.4, "max_length": 1.2, "rate_limit": 0.5}
    assert doc["ok"] is True and doc["violations"] == [] and doc["n_violations"] == 0
    assert (doc["robot_name"], doc["task"]) == ("octahedron", "morph")
    np.testing.assert_allclose(doc["time"], d["time"], rtol=1e-9)
    np.testing.assert_allclose(doc["lengths"], d["lengths"], rtol=1e-9)
    np.testing.assert_allclose(doc["length_rates"], d["length_rates"], rtol=1e-9, atol=1e-12)


def _brute_violations(d):
    out = set()
    for k in range(len(d["time"])):
        for j in range(len(d["edges"])):
            L, r = d["lengths"][k, j], d["length_rates"][k, j]
            if L < d["min_length"] - TOL.feasibility_atol:
                out.add(("min_length", j, k))
            if L > d["max_length"] + TOL.feasibility_atol:
                out.add(("max_length", j, k))
            if d.get("rate_limit") and abs(r) > d["rate_limit"] + TOL.feasibility_atol:
                out.add(("rate", j, k))
    return out


def test_violations_found_exactly():
    d = synthetic_trajectory(n_frames=20)
    rng = np.random.default_rng(5)
    d["lengths"][3, 2] = 1.5
    d["lengths"][7, 5] = 0.1
    d["length_rates"][5:9, 4] = -0.9
    d["lengths"][9, 1] = d["max_length"] + 0.5 * TOL.feasibility_atol  # within the tolerance: fine
    d["length_rates"][10, 0] = d["rate_limit"] * (1 + 1e-9)  # likewise
    noisy = rng.random(d["lengths"].shape) < 0.05
    d["lengths"][noisy] += rng.choice([-1.0, 1.0], size=noisy.sum())
    table = actuator_commands(d)
    assert {(v.kind, v.actuator, v.frame) for v in table.violations} == _brute_violations(d)
    v = next(v for v in table.violations if (v.actuator, v.frame, v.kind) == (4, 5, "rate"))
    assert (v.value, v.limit, v.time) == (-0.9, 0.5, d["time"][5])
    assert not table.ok


def test_no_rate_limit_means_rates_unchecked():
    d = synthetic_trajectory(n_frames=6)
    d["length_rates"][1, 1] = 100.0
    assert not actuator_commands(d).ok
    del d["rate_limit"]
    table = actuator_commands(d)
    assert table.ok and table.rate_limit is None


def test_lengths_and_rates_derived_when_absent():
    d = synthetic_trajectory(n_frames=6)
    bare = {k: v for k, v in d.items() if k not in ("lengths", "length_rates")}
    table = actuator_commands(bare)
    np.testing.assert_allclose(table.lengths, d["lengths"], atol=1e-12)
    np.testing.assert_allclose(table.length_rates, d["length_rates"], atol=1e-12)


def test_describe_violations_groups_frames():
    d = synthetic_trajectory(n_frames=20)
    d["length_rates"][[2, 3, 4, 9], 4] = 0.8
    text = describe_violations(actuator_commands(d))
    assert "actuator 4 (1-2) |rate| above rate_limit (0.5 m/s) at frames 2-4, 9" in text
    assert describe_violations(actuator_commands(synthetic_trajectory())).startswith("every length")


def test_cli_export_exit_codes(tmp_path, capsys):
    good = save(synthetic_trajectory(n_frames=10), tmp_path / "good.npz")
    assert main(["export", str(good), "--to", str(tmp_path / "ok.csv")]) == 0
    assert "12 actuators x 10 time steps" in capsys.readouterr().out

    d = synthetic_trajectory(n_frames=10)
    d["lengths"][4, 7] = 2.0
    bad = save(d, tmp_path / "bad.npz")
    t4 = float(d["time"][4])
    assert main(["export", str(bad), "--to", str(tmp_path / "bad.json")]) == 1
    out = capsys.readouterr().out
    assert "actuator 7" in out and "longer than max_length" in out and "frames 4" in out
    doc = json.loads((tmp_path / "bad.json").read_text())  # written anyway
    assert doc["ok"] is False and doc["violations"][0] == {
        "kind": "max_length", "actuator": 7, "frame": 4, "time": pytest.approx(t4), "value": 2.0, "limit": 1.2,
    }  # fmt: skip

    assert main(["export", str(good), "--to", str(tmp_path / "x.txt")]) == 2
    assert "unknown command file suffix '.txt'" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "none.npz"), "--to", str(tmp_path / "x.csv")]) == 2
    assert "none.npz" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_unknown_suffix_from_the_library(tmp_path):
    with pytest.raises(InputError, match=r"use \.csv or \.json"):
        export_commands(synthetic_trajectory(), tmp_path / "c.xlsx")
