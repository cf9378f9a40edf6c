"""``larkit info`` and ``larkit list``: output and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from larkit.cli import main


def test_info_json_has_the_documented_keys(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", "pyramid34", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["n_vertices"] == 34 and data["n_edges"] == 108 and data["rank"] == 96
    assert data["infinitesimally_rigid"] is True and data["minimally_rigid"] is False
    assert data["n_flexes"] == 0 and data["n_self_stresses"] == 12


def test_info_human_report(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", "fig2-degenerate"]) == 0
    out = capsys.readouterr().out
    assert "infinitesimally rigid no" in out and "flexes               1" in out


def test_list_names_every_builtin(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("pyramid34", "tetrahedron", "fig2-overbraced", "octet-NXxNYxNZ"):
        assert name in out


def test_bad_robot_file_is_one_line_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(
        '{"vertices": [[0,0,0],[1,0,0]], "edges": [[0,5]], "actuator": {"min_length":0.1,"max_length":2,"diameter":0}}'
    )
    proc = subprocess.run([sys.executable, "-m", "larkit", "info", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert str(bad) in lines[0] and "edges[0]: vertex 5 does not exist" in lines[0]


def test_unknown_option_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["info", "pyramid34", "--colour"])
    assert exc.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
