"""``larkit sweep``: specs checked against the task's parser, runs on Dask equal to runs one by one,
a real scheduler and workers, a killed worker, failures retried once, resume, the table and figures."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from larkit.cli import build_parser, main
from larkit.sweep.spec import load_spec, parse_spec
from larkit.sweep.table import BASE_COLUMNS, ResultsTable, summary_scalars

ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}


def is_timing(key: str) -> bool:
    """Summary keys that measure the machine, not the run (wall, step, check and figure times)."""
    return key.endswith(("_time_s", "_ms"))


def write_spec(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def tiny_spec(tmp_path: Path, grid: str, steps: int = 5) -> Path:
    return write_spec(
        tmp_path / "spec.toml",
        f'task = "locomote"\n[fixed]\nrobot = "pyramid34"\nmax-steps = {steps}\nno_figures = true\n[grid]\n{grid}\n',
    )


def read_journal(out: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]


def wait_for(predicate: Any, timeout: float, what: str) -> None:
    """Poll an event (a file, a count) until it holds; the timeout only bounds a broken test."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


# --- the spec ---------------------------------------------------------------------------------


BAD_SPECS = [
    ('task = "fly"\n', "task 'fly' is not a sweepable task"),
    ('task = "locomote"\n[fixed]\nrobot = "pyramid34"\n[grid]\nbogus = [1]\n', "has no option --bogus"),
    ('task = "locomote"\n[fixed]\nrobot = "pyramid34"\n[grid]\nspeed = []\n', "empty list"),
    ('task = "locomote"\n[fixed]\nrobot = "pyramid34"\n[grid]\n', "[grid] is empty"),
    ('task = "locomote"\n[fixed]\nrobot = "pyramid34"\n[grid]\nspeed = ["fast"]\n', "expected a number"),
    ('task = "locomote"\n[fixed]\nrobot = "pyramid34"\n[grid]\nmax-steps = [2.5]\n', "expected an integer"),
    ('task = "locomote"\n[fixed]\nrobot = "pyramid34"\nno-recovery = 1\n', "expected true or false"),
    ('task = "locomote"\n[fixed]\nrobot = "pyramid34"\n[grid]\ncost = ["nope"]\n', "expected one of"),
    ('task = "locomote"\n[grid]\ncost = ["sparse"]\n', "robot: required"),
    ('task = "locomote"\n[fixed]\nrobot = "pyramid34"\nout = "x"\n', "set by the sweep itself"),
    ('task = "locomote"\nseeds = [1]\n[fixed]\nrobot = "pyramid34"\n', "has no --seed option"),
    ('task = "locomote"\n[fixed]\nrobot = "pyramid34"\nspeed = 0.1\n[grid]\nspeed = [0.2]\n', "in both"),
    ('task = "locomote"\nfixd = 1\n', "unknown top-level key 'fixd'"),
    ("task = locomote\n", "not valid TOML"),
]


@pytest.mark.parametrize(("text", "message"), BAD_SPECS)
def test_a_bad_spec_is_exit_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, message: str
) -> None:
    spec = write_spec(tmp_path / "bad.toml", text)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert str(spec) in err  # says where
    assert not (tmp_path / "out").exists()  # nothing started


def test_a_bad_spec_from_the_console_script_has_no_traceback(tmp_path: Path) -> None:
    spec = tiny_spec(tmp_path, 'speed = ["fast"]')
    proc = subprocess.run(
        [sys.executable, "-m", "larkit", "sweep", str(spec)], capture_output=True, text=True, env=ENV, timeout=120
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr


def test_grid_cases_and_seeds_expand_to_command_lines_the_task_parses_back(tmp_path: Path) -> None:
    spec = load_spec(
        write_spec(
            tmp_path / "s.toml",
            'task = "morph"\nseeds = [0, 1]\n[fixed]\nrobot = "pyramid34"\niterations = 2\n'
            '[grid]\ntarget = ["cube", "l-shape"]\nplacement = ["paper", "aligned"]\nkappa_final = [0.01]\n'
            '[[case]]\ntarget = "cube"\ndescent = "scaled"\n',
        )
    )
    assert len(spec.runs) == (2 * 2 * 1 + 1) * 2
    assert spec.swept_keys == ("target", "placement", "kappa_final", "descent")
    assert len({r.run_id for r in spec.runs}) == len(spec.runs)
    parser = build_parser()
    for run in spec.runs:
        ns = parser.parse_args(list(run.argv))  # the task's own parser, independently of the sweep's checks
        assert ns.command == "morph" and ns.quiet
        for key, value in run.params.items():
            assert getattr(ns, key) == value, (key, run.argv)
        assert run.seed == ns.seed
    # The same spec written with dashes or underscores names the same runs.
    a = parse_spec({"task": "locomote", "fixed": {"robot": "pyramid34", "max-steps": 5}, "grid": {"speed": [0.1]}})
    b = parse_spec({"task": "locomote", "fixed": {"robot": "pyramid34", "max_steps": 5}, "grid": {"speed": [0.1]}})
    assert [r.run_id for r in a.runs] == [r.run_id for r in b.runs] and a.runs[0].argv == b.runs[0].argv


def test_only_tasks_whose_command_exists_are_sweepable() -> None:
    from larkit.sweep.spec import TASKS, available_tasks

    commands = set(next(a for a in build_parser()._actions if hasattr(a, "choices") and a.choices).choices)
    assert set(available_tasks()) == set(TASKS) & commands
    assert {"locomote", "morph"} <= set(available_tasks())


# --- the table ------------------------------------------------------------------------------------


def test_table_files_hold_the_journal_rows(tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    table = ResultsTable(tmp_path, ["a", "b"], leading=["speed"])
    rows = [
        {"run": "b", "speed": 0.2, "status": "failed", "error": "x", **summary_scalars(None, set())},
        {"run": "a", "speed": 0.1, "status": "ok", **summary_scalars({"speed": 0.1, "n": 3, "v": [1]}, {"speed"})},
        {"run": "b", "speed": 0.2, "status": "ok", **summary_scalars({"n": 4.5, "nan": float("nan")}, {"speed"})},
    ]
    for row in rows:
        table.record(row)
    table.flush()
    table.close()
    assert len(read_journal(tmp_path)) == 3
    got = pq.read_table(tmp_path / "results.parquet").to_pylist()
    assert [r["run"] for r in got] == ["a", "b"]  # the spec's order, the last attempt of each
    assert got[0]["summary_speed"] == 0.1 and got[0]["n"] == 3 and "v" not in got[0]
    assert got[1]["n"] == 4.5 and got[1]["nan"] is None and got[1]["error"] is None
    with (tmp_path / "results.csv").open() as fh:
        csv_rows = list(csv.DictReader(fh))
    assert list(csv_rows[0])[:3] == ["speed", "run", "seed"]
    assert [r["status"] for r in csv_rows] == ["ok", "ok"] and csv_rows[1]["n"] == "4.5"
    again = ResultsTable(tmp_path, ["a", "b"], leading=["speed"])
    assert again.load() == 2 and again.rows["b"]["status"] == "ok"


def test_an_interrupt_between_journal_and_memory_leaves_the_table_equal_to_the_journal(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The signal lands after a row's journal line is written, before the row is in memory.
    table = ResultsTable(tmp_path, ["a", "b"], leading=["speed"])
    table.record({"run": "a", "speed": 0.1, "status": "ok"})
    real_fsync = os.fsync

    def interrupted(fd: int) -> None:
        real_fsync(fd)
        raise KeyboardInterrupt

    monkeypatch.setattr(table, "_last_sync", -1e9)
    monkeypatch.setattr(os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        table.record({"run": "b", "speed": 0.2, "status": "ok"})
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert "b" not in table.rows  # the half-updated state the race leaves
    table.catch_up()
    with (tmp_path / "results.csv").open() as fh:
        assert [r["run"] for r in csv.DictReader(fh)] == [r["run"] for r in read_journal(tmp_path)] == ["a", "b"]


def test_figures_of_each_metric_against_each_swept_parameter(tmp_path: Path) -> None:
    from larkit.sweep.figures import plot_metrics

    spec = parse_spec(
        {"task": "locomote", "fixed": {"robot": "pyramid34"}, "grid": {"cost": ["formation", "sparse"], "speed": [1.0]}}
    )
    rows = [
        {**r.swept, "run": r.run_id, "status": "ok", "completed": i == 0, "com_path_rms_error_m": 0.01 * i}
        for i, r in enumerate(spec.runs)
    ]
    files = plot_metrics(rows, spec, tmp_path / "figures")
    assert sorted(p.name for p in files) == ["com_path_rms_error_m.png", "completed.png"]
    assert all(p.stat().st_size > 1000 for p in files)


# --- on Dask ---------------------------------------------------------------------------------------


def test_a_local_cluster_of_two_gives_the_numbers_of_the_runs_one_by_one(tmp_path: Path) -> None:
    spec = tiny_spec(tmp_path, 'cost = ["formation", "min-rate"]\nspeed = [0.1, 0.3]')
    out = tmp_path / "sweep"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "2", "--quiet", "--no-figures"]) == 0
    rows = {(r["cost"], r["speed"]): r for r in read_journal(out)}
    assert len(rows) == 4 and all(r["attempts"] == 1 for r in rows.values())
    assert all(r["worker"].startswith("tcp://127.0.0.1:") for r in rows.values())
    for (cost, speed), row in rows.items():
        run_dir = tmp_path / f"alone-{cost}-{speed}"
        alone_argv = ["locomote", "pyramid34", "--max-steps", "5", "--no-figures", "--quiet", "--cost", cost]
        rc = main([*alone_argv, "--speed", str(speed), "--out", str(run_dir)])
        alone = json.loads((run_dir / "summary.json").read_text())
        assert row["returncode"] == rc and row["status"] == ("ok" if rc == 0 else "stopped")
        compared = 0
        for key, value in summary_scalars(alone, {"cost", "speed", *BASE_COLUMNS}).items():
            if not is_timing(key):
                assert row[key] == value, (cost, speed, key)
                compared += 1
        assert compared >= 15
        swept_summary = json.loads((out / row["dir"] / "summary.json").read_text())
        assert swept_summary["final_com"] == alone["final_com"]  # non-scalars too, in the kept run folder
    assert (out / "results.parquet").is_file() and (out / "results.csv").is_file()


def test_a_failing_run_is_retried_once_recorded_and_resume_runs_only_it(tmp_path: Path) -> None:
    spec = write_spec(
        tmp_path / "spec.toml",
        'task = "locomote"\n[fixed]\nmax-steps = 3\nno-figures = true\n'
        f'[grid]\nrobot = ["pyramid34", "{tmp_path / "missing.json"}"]\n',
    )
    out = tmp_path / "sweep"
    assert main(["sweep", str(spec), "--out", str(out), "--summaries-only", "--quiet", "--no-figures"]) == 1
    journal = read_journal(out)
    bad = [r for r in journal if r["robot"].endswith("missing.json")]
    assert [r["attempts"] for r in bad] == [1, 2] and all(r["status"] == "failed" for r in bad)
    assert "missing.json" in bad[-1]["error"] and bad[-1]["returncode"] == 2
    good = [r for r in journal if r["robot"] == "pyramid34"]
    assert len(good) == 1 and good[0]["status"] == "stopped" and good[0]["dir"] is None
    assert not list((out / "runs").iterdir())  # --summaries-only keeps no run folder
    assert main(["sweep", str(spec), "--out", str(out), "--resume", "--summaries-only", "--quiet", "--no-figures"]) == 1
    again = read_journal(out)
    assert again[: len(journal)] == journal
    assert [r["robot"] for r in again[len(journal) :]] == [bad[0]["robot"]] * 2  # only the failed run


def _kill_own_worker_once(marker: str) -> int:
    if not os.path.exists(marker):
        Path(marker).touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return os.getpid()


def test_the_engine_retries_a_task_whose_worker_died(tmp_path: Path) -> None:
    import cloudpickle

    from larkit.sweep.engine import open_client, run_tasks

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    attempts = []

    def on_attempt(a: Any) -> bool:
        attempts.append(a)
        return a.error is not None

    with open_client(workers=1) as client:
        run_tasks(client, _kill_own_worker_once, [("k", (str(tmp_path / "marker"),))], on_attempt)
    assert [a.number for a in attempts] == [1, 2]
    assert attempts[0].value is None and "KilledWorker" in (attempts[0].error or "")
    assert attempts[1].error is None and isinstance(attempts[1].value, int)


class DaskCluster:
    """A ``dask scheduler`` and ``dask worker`` processes of our own, on 127.0.0.1."""

    def __init__(self, tmp: Path, workers: int, env: dict[str, str]) -> None:
        self.file = tmp / "scheduler.json"
        self.env = env
        self.procs: list[subprocess.Popen] = []
        self.scheduler = self._start(
            "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"
        )
        wait_for(self.file.exists, 120, "the scheduler file")
        self.address = json.loads(self.file.read_text())["address"]
        self.workers = [
            self._start("distributed.cli.dask_worker", "--nthreads", "1", "--no-nanny", "--host", "127.0.0.1")
            for _ in range(workers)
        ]
        from distributed import Client

        with Client(self.address, timeout=60) as client:
            client.wait_for_workers(workers, timeout=120)
            self.worker_pids = client.run(os.getpid)  # address -> pid

    def _start(self, module: str, *args: str) -> subprocess.Popen:
        proc = subprocess.Popen(
            [sys.executable, "-m", module, "--scheduler-file", str(self.file), *args],
            env=self.env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        self.procs.append(proc)
        return proc

    def close(self) -> None:
        for proc in reversed(self.procs):
            if proc.poll() is None:
                proc.terminate()
        for proc in self.procs:
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def test_a_sweep_on_a_running_scheduler_and_workers(tmp_path: Path) -> None:
    cluster = DaskCluster(tmp_path, 2, ENV)
    try:
        spec = tiny_spec(tmp_path, "speed = [0.1, 0.2, 0.3]")
        out = tmp_path / "sweep"
        proc = subprocess.run(
            [sys.executable, "-m", "larkit", "sweep", str(spec), "--out", str(out), "--scheduler", cluster.address],
            capture_output=True,
            text=True,
            env=ENV,
            timeout=600,
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "[3/3]" in proc.stdout
        rows = read_journal(out)
        assert sorted(r["speed"] for r in rows) == [0.1, 0.2, 0.3]
        assert {r["worker"] for r in rows} <= set(cluster.worker_pids)
        assert all(r["status"] == "stopped" and r["steps"] == 5 for r in rows)
        figures = {p.name for p in (out / "figures").iterdir()}
        assert {"com_path_rms_error_m.png", "waypoints_reached.png"} <= figures
    finally:
        cluster.close()


def test_killing_a_worker_mid_sweep_loses_no_finished_result(tmp_path: Path) -> None:
    # The scheduler hands a task whose worker died straight back (no silent re-run), so the
    # sweep's own retry is what finishes it.
    env = {**ENV, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"}
    cluster = DaskCluster(tmp_path, 2, env)
    try:
        spec = tiny_spec(tmp_path, "speed = [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4]", steps=20)
        out = tmp_path / "sweep"
        argv = ["sweep", str(spec), "--out", str(out), "--scheduler", cluster.address, "--no-figures"]
        sweep = subprocess.Popen(
            [sys.executable, "-m", "larkit", *argv],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        journal = out / "results.jsonl"
        wait_for(lambda: journal.exists() and len(journal.read_text().splitlines()) >= 2, 300, "two results")
        before = read_journal(out)
        victim = next(iter(cluster.worker_pids.values()))
        os.kill(victim, signal.SIGKILL)
        stdout, _ = sweep.communicate(timeout=600)
        assert sweep.returncode == 0, stdout
        after = read_journal(out)
        assert after[: len(before)] == before  # nothing finished is lost or rewritten
        final = {r["run"]: r for r in after}
        assert len(final) == 8 and all(r["status"] == "stopped" and r["steps"] == 20 for r in final.values())
        lost = [r for r in after if r["status"] == "failed"]
        assert all(r["attempts"] == 1 and "KilledWorker" in r["error"] for r in lost)  # and each was retried:
        assert all(final[r["run"]]["attempts"] == 2 for r in lost)
        survivors = {a for a, pid in cluster.worker_pids.items() if pid != victim}
        assert {r["worker"] for r in after[len(before) :] if r["status"] != "failed"} <= survivors
    finally:
        if sweep.poll() is None:
            sweep.kill()
        cluster.close()


@pytest.mark.parametrize("path", sorted((Path(__file__).parent.parent / "examples" / "sweeps").glob("*.toml")))
def test_the_example_specs_are_valid(path: Path) -> None:
    spec = load_spec(path)
    assert len(spec.runs) >= 4 and spec.swept_keys


def test_import_larkit_sweep_and_demo_stay_light() -> None:
    heavy = "{'dask', 'distributed', 'pyarrow'}"
    code = f"import sys, larkit, larkit.sweep, larkit.demo; print(sorted({heavy} & set(sys.modules)))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=120)
    assert proc.stdout.strip() == "[]", proc.stdout + proc.stderr


def test_sigterm_writes_the_table_and_resume_runs_only_the_rest(tmp_path: Path) -> None:
    spec = tiny_spec(tmp_path, "speed = [0.05, 0.1, 0.15, 0.2, 0.25, 0.3]", steps=20)
    out = tmp_path / "sweep"
    args = [sys.executable, "-m", "larkit", "sweep", str(spec), "--out", str(out), "--no-figures"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ENV)
    journal = out / "results.jsonl"
    wait_for(lambda: journal.exists() and len(journal.read_text().splitlines()) >= 2, 300, "two results")
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, stdout
    assert "continue with --resume" in stdout
    first = read_journal(out)
    with (out / "results.csv").open() as fh:
        assert {r["run"] for r in csv.DictReader(fh)} == {r["run"] for r in first}  # the table caught up
    assert 2 <= len(first) < 6
    rc = subprocess.run([*args, "--resume"], capture_output=True, text=True, env=ENV, timeout=600)
    assert rc.returncode == 0, rc.stdout + rc.stderr
    assert f"({len(first)} finished before)" in rc.stdout
    final = read_journal(out)
    assert final[: len(first)] == first and len(final) == 6
    assert sorted(r["speed"] for r in final) == [0.05, 0.1, 0.15, 0.2, 0.25, 0.3]


def test_the_demo_on_the_engine_isolates_a_failing_experiment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from larkit import demo

    def plan(settings: demo.DemoSettings) -> list[demo.Experiment]:
        good, bad = settings.out / "good", settings.out / "bad"
        tiny = ("--max-steps", "3", "--no-figures", "--quiet", "--out")
        bad_args = ("locomote", "nope.json", *tiny, str(bad))
        good_args = ("locomote", "pyramid34", *tiny, str(good))
        return [
            demo.Experiment("locomotion/bad", "locomotion", "formation", "x", bad_args, bad),
            demo.Experiment("locomotion/good", "locomotion", "formation", "x", good_args, good),
        ]

    monkeypatch.setattr(demo, "plan_experiments", plan)
    lines: list[str] = []
    results = demo.run_demo(demo.DemoSettings(out=tmp_path, jobs=2, render=False), progress=lines.append)
    by_key = {r["key"]: r for r in results["experiments"]}
    assert by_key["locomotion/bad"]["returncode"] == 2 and by_key["locomotion/bad"]["error"]
    assert "nope.json" in (tmp_path / "bad" / "run.log").read_text()  # the task's own one-line error
    assert by_key["locomotion/good"]["returncode"] == 1 and by_key["locomotion/good"]["summary"]["steps"] == 3
    assert json.loads((tmp_path / "results.json").read_text())["experiments"][1]["key"] == "locomotion/good"
    assert any(line.startswith("[2/2]") for line in lines)
