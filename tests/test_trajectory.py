"""Trajectory files: round trip, the writer's records and crash safety, bad files."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from conftest import start_paused
from larkit.errors import InputError
from larkit.model import ActuatorLimits, Robot
from larkit.terrain import Step
from larkit.trajectory import (
    Trajectory,
    TrajectoryError,
    TrajectoryWriter,
    chunk_folder,
    load_trajectory,
    save_trajectory,
)

POS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
EDGES = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])


def robot() -> Robot:
    return Robot("tet", POS, EDGES, ActuatorLimits(0.5, 2.0, 0.05, rate_limit=0.8), masses=[1, 2, 3, 4])


def frames(T: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    pos = POS[None] + 0.01 * np.cumsum(rng.normal(size=(T, 4, 3)), axis=0)
    rates = rng.normal(size=(T, 6))
    return 0.1 * np.arange(T), pos, rates


def write_run(path: Path, T: int, **kw) -> Trajectory:
    t, pos, rates = frames(T)
    with TrajectoryWriter(path, robot(), task="locomotion", static={"terrain": Step(0.1, 2.0)}, **kw) as w:
        for k in range(T):
            w.append(
                t[k],
                pos[k],
                length_rates=None if k == 0 else rates[k],
                contacts=pos[k, :, 2] < 0.005,
                rolled=k == 3,
                min_clearance=np.float64(k),
            )
    return w.close()


def test_writer_records(tmp_path: Path) -> None:
    T = 7
    traj = write_run(tmp_path / "run.npz", T)
    t, pos, rates = frames(T)
    back = load_trajectory(tmp_path / "run.npz")
    assert back.complete and back.n_frames == T and back.task == "locomotion" and back.robot_name == "tet"
    np.testing.assert_array_equal(back.positions, pos)
    np.testing.assert_array_equal(back.time, t)
    diff = pos[:, EDGES[:, 0]] - pos[:, EDGES[:, 1]]
    np.testing.assert_allclose(back.lengths, np.linalg.norm(diff, axis=2), rtol=1e-15)
    np.testing.assert_allclose(back.com, np.einsum("v,tvk->tk", [0.1, 0.2, 0.3, 0.4], pos), rtol=1e-14)
    # row k is the command applied from time[k] to time[k+1]: the one given with frame k+1
    np.testing.assert_array_equal(back.length_rates[:-1], rates[1:])
    np.testing.assert_array_equal(back.length_rates[-1], 0)
    np.testing.assert_array_equal(back.rolled, np.arange(T) == 3)
    np.testing.assert_array_equal(back.contacts, pos[:, :, 2] < 0.005)
    np.testing.assert_array_equal(back.extra["min_clearance"], np.arange(T))
    assert back.terrain_model() == Step(0.1, 2.0)
    assert back.rate_limit == 0.8 and back.min_angle == 0.0
    np.testing.assert_array_equal(back.masses, [1, 2, 3, 4])
    assert back.robot(2).positions.tolist() == pos[2].tolist()
    np.testing.assert_array_equal(traj.positions, back.positions)
    assert not list(tmp_path.glob("*.tmp")), "temporary files left behind"


def test_save_load_round_trip(tmp_path: Path) -> None:
    traj = write_run(tmp_path / "a.npz", 4)
    traj.target_points = np.random.default_rng(1).normal(size=(10, 3))
    traj.faces = np.array([[0, 1, 2]])
    traj.waypoints = np.array([[0.0, 0.0], [1.0, 2.0]])
    save_trajectory(traj, tmp_path / "b.npz")
    back = load_trajectory(tmp_path / "b.npz")
    for key in (
        "positions",
        "edges",
        "time",
        "com",
        "lengths",
        "length_rates",
        "contacts",
        "rolled",
        "masses",
        "target_points",
        "faces",
        "waypoints",
    ):
        np.testing.assert_array_equal(getattr(back, key), getattr(traj, key), err_msg=key)
    assert back.terrain == traj.terrain and back.diameter == traj.diameter


def test_every_flush_is_readable(tmp_path: Path) -> None:
    path = tmp_path / "run.npz"
    t, pos, _ = frames(5)
    w = TrajectoryWriter(path, robot(), task="morph", flush_every_s=0.0)
    for k in range(5):
        w.append(t[k], pos[k])
        on_disk = load_trajectory(path)
        assert on_disk.n_frames == k + 1 and not on_disk.complete
        assert on_disk.length_rates is None
    assert w.close().complete and load_trajectory(path).complete


def test_exception_inside_context_keeps_frames(tmp_path: Path) -> None:
    path = tmp_path / "run.npz"
    t, pos, _ = frames(5)
    with pytest.raises(KeyboardInterrupt), TrajectoryWriter(path, robot(), task="morph", flush_every_s=3600) as w:
        for k in range(5):
            w.append(t[k], pos[k])
            if k == 2:
                raise KeyboardInterrupt
    back = load_trajectory(path)
    assert back.n_frames == 3 and not back.complete


def _writer_script(path: Path, flush_every_s: float) -> str:
    # SIGINT is ignored in a process started in the background of a non-interactive shell
    # (CI), and Python then keeps it ignored: restore Ctrl-C's KeyboardInterrupt explicitly.
    return textwrap.dedent(f"""
        import signal
        signal.signal(signal.SIGINT, signal.default_int_handler)
        import numpy as np
        from larkit.model import ActuatorLimits, Robot
        from larkit.trajectory import TrajectoryWriter
        pos = np.array({POS.tolist()}); edges = np.array({EDGES.tolist()})
        r = Robot("tet", pos, edges, ActuatorLimits(0.5, 2.0, 0.05))
        with TrajectoryWriter({str(path)!r}, r, task="morph", flush_every_s=float({str(flush_every_s)!r})) as w:
            for k in range(40):
                w.append(0.1 * k, pos + 0.001 * k)
    """)


@pytest.mark.parametrize(("sig", "flush_every_s"), [(signal.SIGKILL, 0.0), (signal.SIGINT, float("inf"))])
def test_signalled_process_leaves_readable_file(tmp_path: Path, sig: signal.Signals, flush_every_s: float) -> None:
    # SIGKILL: no Python cleanup at all, the file holds the frames of the last flush.
    # SIGINT: KeyboardInterrupt, the writer's context flushes and marks the file incomplete.
    # The writer pauses after its 25th frame until signalled (the test hook), so no race.
    path = tmp_path / "run.npz"
    proc = start_paused([sys.executable, "-c", _writer_script(path, flush_every_s)], tmp_path / "paused", 25)
    proc.send_signal(sig)
    assert proc.wait(timeout=120) != 0
    back = load_trajectory(path)
    assert back.n_frames == 25 and not back.complete
    np.testing.assert_allclose(back.positions[-1], POS + 0.024)


def test_pause_hook_is_inert_without_its_variable(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-c", _writer_script(tmp_path / "run.npz", 0.0)], timeout=120, check=True)
    assert proc.returncode == 0 and load_trajectory(tmp_path / "run.npz").n_frames == 40


def test_resume_gives_the_uninterrupted_trajectory(tmp_path: Path) -> None:
    T = 9
    full = write_run(tmp_path / "full.npz", T)
    t, pos, rates = frames(T)
    path = tmp_path / "part.npz"
    with (
        pytest.raises(RuntimeError),
        TrajectoryWriter(path, robot(), task="locomotion", static={"terrain": Step(0.1, 2.0)}, flush_every_s=0) as w,
    ):
        for k in range(T):
            w.append(
                t[k],
                pos[k],
                length_rates=None if k == 0 else rates[k],
                contacts=pos[k, :, 2] < 0.005,
                rolled=k == 3,
                min_clearance=np.float64(k),
            )
            if k == 4:
                raise RuntimeError("crash")
    w2 = TrajectoryWriter.resume(path, flush_every_s=0)
    assert w2.n_frames == 5
    for k in range(5, T):
        w2.append(
            t[k],
            pos[k],
            length_rates=rates[k],
            contacts=pos[k, :, 2] < 0.005,
            rolled=k == 3,
            min_clearance=np.float64(k),
        )
    resumed = w2.close()
    for key in ("positions", "time", "com", "lengths", "length_rates", "contacts", "rolled", "masses"):
        np.testing.assert_array_equal(getattr(resumed, key), getattr(full, key), err_msg=key)
    np.testing.assert_array_equal(resumed.extra["min_clearance"], full.extra["min_clearance"])
    assert resumed.terrain == full.terrain and resumed.complete


def test_writer_rejects_bad_frames(tmp_path: Path) -> None:
    w = TrajectoryWriter(tmp_path / "x.npz", robot(), task="morph")
    with pytest.raises(InputError, match="first frame"):
        w.append(0.0, POS, length_rates=np.zeros(6))
    w.append(0.0, POS)
    with pytest.raises(InputError, match="positions"):
        w.append(0.1, POS[:3])
    with pytest.raises(InputError, match="before the previous"):
        w.append(-1.0, POS)
    with pytest.raises(InputError, match="length_rates"):
        w.append(0.1, POS, length_rates=np.zeros(5))
    with pytest.raises(InputError, match="same records"):
        w.append(0.1, POS, extra_thing=1.0)
    with pytest.raises(InputError, match="standard key"):
        w.append(0.1, POS, lengths=3.0)
    assert w.n_frames == 1
    w2 = TrajectoryWriter(tmp_path / "y.npz", robot(), task="morph")
    w2.append(0.0, POS, score=np.zeros(2))
    with pytest.raises(InputError, match="'score' has shape"):
        w2.append(0.1, POS, score=np.zeros(3))
    w2.append(0.1, POS, score=np.ones(2))  # a rejected frame leaves no partial record
    back = w2.close()
    assert back.n_frames == 2 and back.extra["score"].shape == (2, 2)
    with pytest.raises(InputError, match="after close"):
        w2.append(0.2, POS, score=np.ones(2))


def _save_raw(path: Path, **arrays) -> Path:
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


GOOD = dict(positions=POS[None], edges=EDGES, time=np.zeros(1), min_length=0.5, max_length=2.0, diameter=0.05)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"positions": None}, "key 'positions': missing"),
        ({"positions": np.zeros((1, 4, 2))}, "key 'positions': expected shape"),
        ({"positions": np.full((1, 4, 3), np.nan)}, "key 'positions': non-finite"),
        ({"edges": EDGES.astype(float)}, "key 'edges': expected integer"),
        ({"edges": np.array([[0, 9]])}, "key 'edges': row 0"),
        ({"time": np.zeros(2)}, "key 'time': expected shape"),
        ({"positions": np.zeros((2, 4, 3)), "time": np.array([1.0, 0.0])}, "key 'time': decreases"),
        ({"diameter": np.array([1.0, 2.0])}, "key 'diameter'"),
        ({"max_length": 0.1}, "key 'max_length'"),
        ({"com": np.zeros((2, 3))}, "key 'com'"),
        ({"contacts": np.zeros((1, 4))}, "key 'contacts': expected booleans"),
        ({"terrain": np.array('{"type": "moon"}')}, "key 'terrain'"),
        ({"task": np.array(3)}, "key 'task'"),
        ({"format_version": np.array(99)}, "format version"),
        ({"masses": -np.ones(4)}, "key 'masses'"),
    ],
)
def test_bad_keys(tmp_path: Path, change: dict, match: str) -> None:
    arrays = {**GOOD, **change}
    path = _save_raw(tmp_path / "bad.npz", **{k: v for k, v in arrays.items() if v is not None})
    with pytest.raises(TrajectoryError, match=match) as info:
        load_trajectory(path)
    assert str(path) in str(info.value)


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(TrajectoryError, match="no such file"):
        load_trajectory(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"PK\x03\x04 definitely not a zip")
    with pytest.raises(TrajectoryError, match="not a readable"):
        load_trajectory(junk)
    text = tmp_path / "text.npz"
    text.write_text("hello")
    with pytest.raises(TrajectoryError, match="not a readable"):
        load_trajectory(text)
    pickled = _save_raw(tmp_path / "pickle.npz", **GOOD, robot_name=np.array([{"a": 1}], dtype=object))
    with pytest.raises(TrajectoryError, match="robot_name"):
        load_trajectory(pickled)
    # a valid file loads, and TrajectoryError is an InputError (exit status 2 in the CLI)
    assert load_trajectory(_save_raw(tmp_path / "ok.npz", **GOOD)).n_frames == 1
    assert issubclass(TrajectoryError, InputError)


# --- fuzzing: whatever the bytes or the arrays, loading gives a TrajectoryError or a valid trajectory


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=400))
def test_fuzz_bytes(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "fuzz.npz"
    path.write_bytes(data)
    with pytest.raises(TrajectoryError):
        load_trajectory(path)


_arrays = hnp.arrays(
    dtype=st.sampled_from([np.float64, np.int64, np.bool_, np.dtype("U3")]),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, max_side=4),
)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    key=st.sampled_from(
        [
            *GOOD,
            "com",
            "lengths",
            "length_rates",
            "contacts",
            "rolled",
            "rate_limit",
            "min_angle",
            "masses",
            "robot_name",
            "task",
            "terrain",
            "faces",
            "waypoints",
            "target_points",
            "complete",
            "format_version",
            "anything",
        ]
    ),
    value=_arrays,
)
def test_fuzz_one_key(tmp_path: Path, key: str, value: np.ndarray) -> None:
    path = _save_raw(tmp_path / "fuzz.npz", **{**GOOD, key: value})
    try:
        traj = load_trajectory(path)
    except TrajectoryError as exc:
        assert str(path) in str(exc)
    else:
        assert traj.n_frames >= 1 and traj.positions.shape[2] == 3


def _same(a: Trajectory, b: Trajectory) -> None:
    for f in ("positions", "time", "lengths", "com", "length_rates", "contacts", "rolled"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert a.extra.keys() == b.extra.keys()
    for k in a.extra:
        np.testing.assert_array_equal(a.extra[k], b.extra[k], err_msg=k)


@pytest.mark.parametrize("rates_from", [1, 6])
def test_chunked_flushes_read_back_as_the_frames_so_far(tmp_path: Path, rates_from: int) -> None:
    """Every flush after the first writes only the new frames; a reader sees all of them."""
    T = 23
    t, pos, rates = frames(T, seed=3)
    path = tmp_path / "run.npz"
    w = TrajectoryWriter(path, robot(), task="locomotion", flush_every_s=float("inf"))
    sizes = []
    for k in range(T):
        given = rates[k] if k >= rates_from else None
        w.append(t[k], pos[k], length_rates=given, contacts=pos[k, :, 2] < 0.005, rolled=k % 5 == 0, gap=np.float64(-k))
        if k % 4 == 3 or k == 0:
            w.flush()
            back = load_trajectory(path)
            assert not back.complete and back.n_frames == k + 1
            _same(back, w.trajectory())
            if k > 3:
                chunks = sorted(chunk_folder(path).glob("chunk-*.npz"))
                sizes.append(chunks[-1].stat().st_size)
    base_size = path.stat().st_size
    assert max(sizes) < 1.2 * min(sizes), sizes  # a flush writes only the new frames: O(new), not O(T)
    assert base_size < 2 * min(sizes) + 4000
    final = w.close()
    assert not chunk_folder(path).exists()
    back = load_trajectory(path)
    assert back.complete
    _same(back, final)
    np.testing.assert_array_equal(back.length_rates[rates_from - 1 : -1], rates[rates_from:])


def test_chunks_of_another_session_or_after_a_gap_are_ignored(tmp_path: Path) -> None:
    path = tmp_path / "run.npz"
    t, pos, _ = frames(12)
    w = TrajectoryWriter(path, robot(), task="morph", flush_every_s=0)
    for k in range(8):
        w.append(t[k], pos[k])
    stale = chunk_folder(path) / "chunk-99999999.npz"
    np.savez(stale, chunk_id=np.array("someone-else"), start=np.array(8), positions=pos[8:10], time=t[8:10])
    gap = chunk_folder(path) / "chunk-99999998.npz"
    np.savez(gap, chunk_id=np.array(w._chunk_id), start=np.array(9), positions=pos[9:10], time=t[9:10])
    back = load_trajectory(path)
    assert back.n_frames == 8
    _same(back, w.trajectory())
    (chunk_folder(path) / "chunk-00000003.npz").write_bytes(b"garbage")
    with pytest.raises(TrajectoryError, match=r"chunk-00000003\.npz: not a readable trajectory chunk"):
        load_trajectory(path)


def test_resume_after_chunked_flushes_gives_the_uninterrupted_trajectory(tmp_path: Path) -> None:
    T = 30
    t, pos, rates = frames(T, seed=5)

    def append(w: TrajectoryWriter, k: int) -> None:
        w.append(t[k], pos[k], length_rates=rates[k] if k else None, contacts=pos[k, :, 2] < 0.005, rolled=k == 7)

    full = TrajectoryWriter(tmp_path / "full.npz", robot(), task="locomotion", flush_every_s=float("inf"))
    for k in range(T):
        append(full, k)
    ref = full.close()
    path = tmp_path / "part.npz"
    w = TrajectoryWriter(path, robot(), task="locomotion", flush_every_s=0)
    for k in range(13):
        append(w, k)
    del w  # killed: 13 frames on disk as a base file and 12 chunks
    assert len(list(chunk_folder(path).glob("chunk-*.npz"))) == 12
    w2 = TrajectoryWriter.resume(path, flush_every_s=0)
    assert w2.n_frames == 13
    for k in range(13, T):
        append(w2, k)
    _same(load_trajectory(path), w2.trajectory())
    _same(w2.close(), ref)
    _same(load_trajectory(path), ref)


def test_sigkill_in_the_middle_of_a_chunk_write_keeps_every_flushed_frame(tmp_path: Path) -> None:
    """A real SIGKILL while numpy is writing the 6th chunk: half a temporary file, never a broken one."""
    path = tmp_path / "run.npz"
    script = textwrap.dedent(f"""
        import os, signal, numpy as np
        import larkit.trajectory as tr
        from larkit.model import ActuatorLimits, Robot
        pos = np.array({POS.tolist()}); edges = np.array({EDGES.tolist()})
        r = Robot("tet", pos, edges, ActuatorLimits(0.5, 2.0, 0.05))
        real = np.savez
        calls = []
        def savez(fh, **arrays):
            calls.append(1)
            if len(calls) == 7:  # the base file, then chunks 1..5; die inside chunk 6
                fh.write(b"PK\\x03\\x04 half a zip")
                fh.flush()
                os.kill(os.getpid(), signal.SIGKILL)
            real(fh, **arrays)
        tr.np.savez = savez
        w = tr.TrajectoryWriter({str(path)!r}, r, task="morph", flush_every_s=0.0)
        for k in range(40):
            w.append(0.1 * k, pos + 0.001 * k, length_rates=np.full(6, 0.01 * k) if k else None)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert list(chunk_folder(path).glob(".*.tmp")), "the kill should have left a half-written temporary file"
    back = load_trajectory(path)
    assert back.n_frames == 6 and not back.complete
    np.testing.assert_allclose(back.positions, POS[None] + 0.001 * np.arange(6)[:, None, None])
    np.testing.assert_allclose(back.length_rates[:5], 0.01 * np.arange(1, 6)[:, None] * np.ones(6))
    np.testing.assert_array_equal(back.length_rates[5], 0)


def test_format_1_files_still_load_and_keep_their_version(tmp_path: Path) -> None:
    t, pos, _ = frames(4)
    old = Trajectory(pos, EDGES, t, 0.5, 2.0, 0.05, rolled=np.array([False, False, True, False]), format_version=1)
    save_trajectory(old, tmp_path / "v1.npz")
    back = load_trajectory(tmp_path / "v1.npz")
    assert back.format_version == 1 and back.rolled.tolist() == [False, False, True, False]
    with np.load(tmp_path / "v1.npz") as z:  # a file from before the key existed counts as version 1
        arrays = {k: z[k] for k in z.files if k != "format_version"}
    np.savez(tmp_path / "nokey.npz", **arrays)
    assert load_trajectory(tmp_path / "nokey.npz").format_version == 1
    w = TrajectoryWriter.resume(tmp_path / "v1.npz")
    w.append(1.0, pos[-1])
    assert w.close().format_version == 1 and load_trajectory(tmp_path / "v1.npz").format_version == 1
    assert write_run(tmp_path / "new.npz", 3).format_version == 2
