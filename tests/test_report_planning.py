"""The demo report's planning section carries the benchmark's own table (issue 17, item 4)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from larkit.report import PLANNING_DOC, benchmark_tables

ROOT = Path(__file__).parents[1]


def _bench_module():
    spec = importlib.util.spec_from_file_location("bench_planning", ROOT / "benchmarks" / "bench_planning.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_planning"] = mod
    spec.loader.exec_module(mod)
    return mod


def _row(robot: str, kind: str, search: str, reached: bool, t: float) -> dict:
    return {
        "robot": robot,
        "kind": kind,
        "scene": f"{kind}#0",
        "search": search,
        "reached": reached,
        "follower": {"reached": False},
        "plan_time_s": t,
        "rolls": 5,
        "path_ratio": 1.1,
        "edges_tried": 9,
        "check_ok": True,
    }


def test_the_report_reads_back_the_totals_the_benchmark_wrote(tmp_path: Path) -> None:
    bench = _bench_module()
    rows = [
        _row("octahedron", "flat", "astar", True, 2.0),
        _row("octahedron", "flat", "tree", True, 1.0),
        _row("octahedron", "wall-gap", "astar", False, 3.0),
        _row("octahedron", "wall-gap", "tree", True, 4.0),
    ]
    doc = tmp_path / "planning.md"
    doc.write_text(f"intro\n\n<!-- bench_planning:begin -->\n{bench.table(rows)}\n<!-- bench_planning:end -->\n")
    tables = benchmark_tables(doc)
    header, totals = tables[0]
    assert {r[header.index("kind")] for r in totals} == {"all"}  # only the totals of the per-kind table
    success = {r[header.index("search")]: r[header.index("planner success")] for r in totals}
    assert success == {"astar": "1/2", "tree": "2/2"}  # counted from the rows, not copied
    assert len(tables) == 2 and all(len(r) == len(h) for h, rs in tables for r in rs)  # and the paired one


def test_missing_docs_or_markers_give_no_table(tmp_path: Path) -> None:
    assert benchmark_tables(tmp_path / "absent.md") == []
    (tmp_path / "plain.md").write_text("| a | b |\n|---|---|\n| 1 | 2 |\n")
    assert benchmark_tables(tmp_path / "plain.md") == []


def test_the_committed_planning_doc_has_a_benchmark_table() -> None:
    tables = benchmark_tables(PLANNING_DOC)
    assert tables and tables[0][1], "docs/planning.md: the benchmark's table (bench_planning.py --docs) is missing"


def test_the_demo_progress_line_of_a_plan_says_whether_it_reached() -> None:
    from larkit.demo import _status_word

    assert _status_word({"kind": "plan", "summary": {"reached": True, "rolls": 8}}) == "reached (8 rolls)"
    assert _status_word({"kind": "plan", "summary": {"reached": False, "reason": "edge_budget"}}) == (
        "not reached (edge_budget)"
    )
    assert _status_word({"kind": "morph", "summary": {"chamfer_distance": 0.0291}}) == "chamfer 0.029 m"
