"""``benchmarks/mutation_report.py --update`` applies a newer re-check to a recorded
module's after, leaves its before alone, and refuses names the record does not hold."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import mutation_report  # noqa: E402


def _record(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setattr(mutation_report, "RESULTS", tmp_path)
    before = {"larkit.check.x_f__mutmut_1": "killed", "larkit.check.x_f__mutmut_2": "survived"}
    after = dict(before, **{"larkit.check.x_f__mutmut_3": "not checked"})
    path = tmp_path / "checker.json"
    data = {
        "module": "checker",
        "commands": ["first"],
        "before": mutation_report.encode(before),
        "after": mutation_report.encode(after),
    }
    path.write_text(json.dumps(data))
    return path


def _recheck(tmp_path: Path, statuses: dict[str, str]) -> Path:
    path = tmp_path / "recheck.json"
    path.write_text(json.dumps({"results": [{"module": "checker", "recheck": statuses}]}))
    return path


def test_update_applies_a_recheck_to_the_after_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    record = _record(tmp_path, monkeypatch)
    rc = _recheck(
        tmp_path,
        {
            "larkit.check.x_f__mutmut_2": "killed",
            "larkit.check.x_f__mutmut_3": "survived",
            "larkit.check.x_f__mutmut_1": "not checked",  # a stopped re-check's unreached mutant
        },
    )
    assert mutation_report.main(["--update", "checker", "--recheck", str(rc), "--command", "second"]) == 0
    data = json.loads(record.read_text())
    assert mutation_report.decode(data["before"]) == {
        "larkit.check.x_f__mutmut_1": "killed",
        "larkit.check.x_f__mutmut_2": "survived",
    }
    assert mutation_report.decode(data["after"]) == {
        "larkit.check.x_f__mutmut_1": "killed",
        "larkit.check.x_f__mutmut_2": "killed",
        "larkit.check.x_f__mutmut_3": "survived",
    }
    assert data["commands"] == ["first", "second"]


def test_update_refuses_a_renumbered_mutant(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    record = _record(tmp_path, monkeypatch)
    old = record.read_text()
    rc = _recheck(tmp_path, {"larkit.check.x_f__mutmut_9": "killed"})
    with pytest.raises(SystemExit, match=r"1 mutants not in .*collect the module again"):
        mutation_report.main(["--update", "checker", "--recheck", str(rc)])
    assert record.read_text() == old


def test_update_replaces_an_edited_function_whole(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    record = _record(tmp_path, monkeypatch)
    rc = _recheck(tmp_path, {"larkit.check.x_f__mutmut_1": "killed", "larkit.check.x_f__mutmut_2": "killed"})
    other = tmp_path / "other.json"  # a re-check of other functions, applied after: leaves x_f alone
    other.write_text(json.dumps({"results": [{"module": "checker", "recheck": {}}]}))
    args = ["--update", "checker", "--recheck", str(rc), "--recheck", str(other), "--replace", "larkit.check.x_f"]
    assert mutation_report.main(args) == 0
    data = json.loads(record.read_text())
    assert mutation_report.decode(data["after"]) == {  # the old mutant 3 is gone with the old code
        "larkit.check.x_f__mutmut_1": "killed",
        "larkit.check.x_f__mutmut_2": "killed",
    }
    assert mutation_report.decode(data["before"])["larkit.check.x_f__mutmut_2"] == "survived"


def test_update_replace_needs_every_mutant_of_the_function(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    record = _record(tmp_path, monkeypatch)
    old = record.read_text()
    rc = _recheck(tmp_path, {"larkit.check.x_f__mutmut_2": "killed"})  # mutant 1 missing
    with pytest.raises(SystemExit, match="needs every mutant"):
        mutation_report.main(["--update", "checker", "--recheck", str(rc), "--replace", "larkit.check.x_f"])
    assert record.read_text() == old
