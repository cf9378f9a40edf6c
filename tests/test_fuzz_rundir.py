"""Fuzzing ``--resume`` (issue 14 item 2): any damage to a run folder's run.json, summary.json
or trajectory.npz either resumes or raises a LarkitError with a one-line message; nothing
else escapes (no AttributeError, no traceback)."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import larkit
from larkit.errors import LarkitError

json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-10, 10)
    | st.sampled_from([float("nan"), float("inf"), -1.0, 0.0, 1e-9, 0.5, 1e300])
    | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)
SETTINGS = settings(
    max_examples=int(os.environ.get("LARKIT_FUZZ_EXAMPLES", "40")),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)


@pytest.fixture(scope="module")
def bases(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """An interrupted-looking run of each task: resuming it runs one more frame."""
    root = tmp_path_factory.mktemp("bases")
    larkit.locomote("octet-1x1x1", max_steps=1, out=root / "loco", figures=False, check=False)
    larkit.morph("octahedron", target="cube", iterations=1, points=40, out=root / "morph", figures=False, check=False)
    for d, key in ((root / "loco", "max_steps"), (root / "morph", "iterations")):
        run = json.loads((d / "run.json").read_text())
        run["options"][key] = 2
        (d / "run.json").write_text(json.dumps(run))
        s = json.loads((d / "summary.json").read_text())
        s["complete"] = False
        (d / "summary.json").write_text(json.dumps(s))
    return {"loco": root / "loco", "morph": root / "morph"}


def _resume_is_clean(folder: Path) -> None:
    try:
        larkit.resume(folder, figures=False, check=False)
    except LarkitError as exc:
        assert "\n" not in str(exc) and str(exc), repr(exc)


def _copy(base: Path) -> Path:
    d = Path(tempfile.mkdtemp(prefix="fuzz-run-"))
    shutil.copytree(base, d / "r")
    return d / "r"


def _mutate(data: st.DataObject, value: Any) -> Any:
    """``value`` with one node replaced by a random JSON value (or deleted from its parent)."""
    if isinstance(value, dict) and value and data.draw(st.booleans()):
        key = data.draw(st.sampled_from(sorted(value)))
        if data.draw(st.integers(0, 4)) == 0:
            return {k: v for k, v in value.items() if k != key}
        return {**value, key: _mutate(data, value[key])}
    if isinstance(value, list) and value and data.draw(st.booleans()):
        i = data.draw(st.integers(0, len(value) - 1))
        return [*value[:i], _mutate(data, value[i]), *value[i + 1 :]]
    return data.draw(json_values)


def test_the_bases_resume(bases: dict[str, Path]) -> None:
    for kind, base in bases.items():
        run = larkit.resume(_copy(base), figures=False, check=False)
        assert run.kind == ("locomotion" if kind == "loco" else kind)
        assert run.summary["complete"] and run.trajectory.n_frames == 3


@pytest.mark.parametrize("kind", ["loco", "morph"])
@pytest.mark.parametrize("name", ["run.json", "summary.json"])
@SETTINGS
@given(data=st.data())
def test_fuzzed_json_of_a_run_folder(bases: dict[str, Path], kind: str, name: str, data: st.DataObject) -> None:
    d = _copy(bases[kind])
    value = _mutate(data, json.loads((d / name).read_text()))
    (d / name).write_text(json.dumps(value))
    _resume_is_clean(d)
    shutil.rmtree(d.parent)


@pytest.mark.parametrize("kind", ["loco", "morph"])
@SETTINGS
@given(cut=st.floats(0.0, 1.0), flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 255)), max_size=3))
def test_fuzzed_trajectory_bytes(bases: dict[str, Path], kind: str, cut: float, flips: list[tuple[float, int]]) -> None:
    d = _copy(bases[kind])
    raw = bytearray((d / "trajectory.npz").read_bytes())
    for where, byte in flips:
        raw[int(where * (len(raw) - 1))] = byte
    if cut < 0.5:  # half the examples also truncated
        raw = raw[: int(2 * cut * len(raw))]
    (d / "trajectory.npz").write_bytes(bytes(raw))
    _resume_is_clean(d)
    shutil.rmtree(d.parent)
