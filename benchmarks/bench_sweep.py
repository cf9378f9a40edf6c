"""Sweeps on Dask: a 40-run sweep on 1 and 2 local workers, the engine's overhead per run,
and from these figures an estimate of a 10,000-run study on 100 cores.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_sweep.py [--repeats 3] [--steps 10]``

The 1- and 2-worker sweeps alternate in one run, so their ratio is measured side by side.
Each sweep is timed from the start of ``run_sweep`` (so it includes starting the local
cluster, measured apart as well) to its table written, without figures.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

SPEC = """task = "locomote"
[fixed]
robot = "pyramid34"
max-steps = {steps}
no-figures = true
[grid]
cost = ["formation", "min-rate"]
speed = [{speeds}]
"""


def _noop(i: int) -> int:
    return i


def one_sweep(tmp: Path, steps: int, workers: int, tag: str) -> dict[str, float]:
    from larkit.sweep import SweepSettings, run_sweep
    from larkit.sweep.table import ResultsTable

    speeds = ", ".join(f"{0.05 + 0.01 * i:.2f}" for i in range(20))
    spec = tmp / f"spec-{tag}.toml"
    spec.write_text(SPEC.format(steps=steps, speeds=speeds))
    out = tmp / f"out-{tag}"
    t0 = time.perf_counter()
    result = run_sweep(
        SweepSettings(spec=spec, out=out, workers=workers, progress=False, figures=False, summaries_only=True),
        say=lambda _m: None,
    )
    wall = time.perf_counter() - t0
    table = ResultsTable(out, [], [])
    table.load()
    runs = [r["wall_time_s"] for r in table.rows.values()]
    assert result["runs"] == 40 and result["counts"]["failed"] == 0, result
    return {"wall": wall, "run_sum": sum(runs), "run_median": statistics.median(runs)}


def _warm_up() -> float:
    """A fresh worker's first-run cost: importing the CLI and a task's modules, s."""
    t0 = time.perf_counter()
    from larkit.cli import build_parser
    from larkit.locomotion import rundir  # noqa: F401

    build_parser()
    return time.perf_counter() - t0


def engine_overhead(n: int) -> tuple[float, float, float]:
    """(cluster start s, worker warm-up s, round trip per no-op task s) on a local cluster of 1 worker."""
    from larkit.sweep.engine import open_client, run_tasks

    t0 = time.perf_counter()
    with open_client(workers=1) as client:
        start = time.perf_counter() - t0
        warm = float(client.submit(_warm_up, pure=False).result())
        done: list[int] = []
        t1 = time.perf_counter()
        run_tasks(client, _noop, [(str(i), (i,)) for i in range(n)], lambda a: done.append(a.value) is not None)
        per = (time.perf_counter() - t1) / n
    assert sorted(done) == list(range(n))
    return start, warm, per


def record_cost(n: int) -> float:
    """Time to journal one row (write, flush; fsync at most every 0.2 s), s; tables not rewritten."""
    from larkit.sweep.table import ResultsTable

    with tempfile.TemporaryDirectory() as d:
        table = ResultsTable(Path(d), [], [])
        table._last_flush = float("inf")  # measure the journal alone
        t0 = time.perf_counter()
        for i in range(n):
            table.record({"run": f"r{i}", "status": "ok", **{f"m{k}": float(k) for k in range(35)}})
        per = (time.perf_counter() - t0) / n
        table.close()
    return per


def table_flush(n: int) -> float:
    """Time to rewrite results.csv and results.parquet of ``n`` rows of a locomote sweep's width, s."""
    from larkit.sweep.table import ResultsTable

    with tempfile.TemporaryDirectory() as d:
        table = ResultsTable(Path(d), [], ["cost", "speed"])
        for i in range(n):
            row = {"run": f"r{i}", "cost": "formation", "speed": 0.1, "status": "ok", "wall_time_s": 0.5}
            row.update({f"metric_{k}": float(i * k) for k in range(35)})
            table.rows[row["run"]] = row
            table.order.append(row["run"])
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            table.flush()
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=10, help="max-steps of each locomote run")
    args = ap.parse_args()
    res: dict[int, list[dict[str, float]]] = {1: [], 2: []}
    with tempfile.TemporaryDirectory() as d:
        for rep in range(args.repeats):
            for workers in (1, 2):
                res[workers].append(one_sweep(Path(d), args.steps, workers, f"{workers}-{rep}"))
    start, warm, per_task = engine_overhead(200)
    flush_10k = table_flush(10_000)
    journal = record_cost(500)
    load = os.getloadavg()

    med = {w: {k: statistics.median(r[k] for r in res[w]) for k in res[w][0]} for w in res}
    print(f"40-run sweep: locomote pyramid34, max-steps {args.steps}, no figures; medians of {args.repeats}")
    print(f"machine: {os.cpu_count()} cores, load average at the end {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}")
    print("| workers | sweep wall s | sum of run wall s | run wall median s | speed-up |")
    print("|---|---|---|---|---|")
    for w in (1, 2):
        m = med[w]
        speedup = med[1]["wall"] / m["wall"]
        print(f"| {w} | {m['wall']:.1f} | {m['run_sum']:.1f} | {m['run_median']:.3f} | {speedup:.2f} |")
    ratios = [a["wall"] / b["wall"] for a, b in zip(res[1], res[2], strict=True)]
    print(f"ratio wall(1 worker) / wall(2 workers), per repeat: {', '.join(f'{r:.2f}' for r in ratios)}")
    overhead = (med[1]["wall"] - start - warm - med[1]["run_sum"]) / 40
    print()
    print("| engine figure | value |")
    print("|---|---|")
    print(f"| local cluster start (1 worker), s | {start:.2f} |")
    print(f"| a fresh worker's warm-up (imports of the CLI and the task), s | {warm:.2f} |")
    print(f"| no-op task round trip (200 tasks, 1 worker), ms | {1e3 * per_task:.2f} |")
    what = "sweep overhead per run, 1 worker: (wall - start - warm-up - sum of runs) / 40, ms"
    print(f"| {what} | {1e3 * overhead:.1f} |")
    print(f"| journal one row (write + flush, fsync every 0.2 s), ms | {1e3 * journal:.3f} |")
    print(f"| table rewrite, 10,000 rows x 40 columns (csv + parquet), s | {flush_10k:.2f} |")

    # On paper: 10,000 runs on 100 cores, one worker per core, from the figures above.
    n, cores = 10_000, 100
    per_run = med[1]["run_median"] + max(overhead, per_task)
    waves = -(-n // cores)
    t_runs = waves * per_run
    print()
    print(f"On paper: {n} such runs on {cores} cores (one single-threaded worker each)")
    print(f"  per run: {med[1]['run_median']:.3f} s run + {1e3 * max(overhead, per_task):.1f} ms engine")
    print(f"  {waves} waves x {per_run:.3f} s = {t_runs:.0f} s of runs")
    rate = cores / per_run
    client_cap = 0.9 / journal  # the table rewrites take at most ~10% of the client (10x their write time apart)
    print(
        f"  the client must take {rate:.0f} results/s; journalling alone allows {client_cap:.0f}/s "
        f"({'keeps up' if client_cap > rate else 'the client is the bottleneck'}); the table is rewritten every "
        f"{max(1.0, 10 * flush_10k):.0f} s at 10,000 rows"
    )
    print(f"  plus the cluster's start and each worker's warm-up ({warm:.1f} s): about {t_runs + warm + start:.0f} s")


if __name__ == "__main__":
    main()
