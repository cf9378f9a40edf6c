"""A reduced demo end to end: every section, every figure and viewer it names exists."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from larkit.demo import COSTS, TARGETS, DemoSettings, plan_experiments
from larkit.report import REPORT_SECTIONS


@pytest.fixture(scope="module")
def quick_demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("demo")
    proc = subprocess.run(
        [sys.executable, "-m", "larkit", "demo", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "[11/11]" in proc.stdout  # progress is shown as experiments finish
    return out


def test_plan_covers_the_papers_experiments() -> None:
    plan = plan_experiments(DemoSettings(out=Path("x")))
    keys = {e.key for e in plan}
    assert {f"locomotion/{c}-{m}" for c in COSTS for m in ("paper", "recovery")} <= keys
    assert {f"morph/{t}-{m}" for t in TARGETS for m in ("paper", "aligned")} <= keys
    paper_runs = [e for e in plan if e.kind == "locomotion" and e.method == "paper"]
    assert all("--no-recovery" in e.args for e in paper_runs)


def test_report_has_every_section_and_every_file_it_names(quick_demo: Path) -> None:
    md = (quick_demo / "report.md").read_text()
    html = (quick_demo / "report.html").read_text()
    for section in REPORT_SECTIONS:
        assert f"## {section}" in md and f"<h2>{section}</h2>" in html
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    links = re.findall(r"- \[[^\]]*\]\(([^)]+)\)", md)
    assert len(figures) >= 1 + 6 * 3 + 4 * 2  # combined Fig. 4, per-run Fig. 3-5 and Fig. 7 + history
    assert any(f.endswith(".html") for f in links) and any(f.endswith(".gif") for f in links)
    for ref in figures + links:
        assert (quick_demo / ref).is_file(), ref
    assert set(re.findall(r"src='([^']+)'", html)) == set(figures)


def test_results_table_has_every_run(quick_demo: Path) -> None:
    results = json.loads((quick_demo / "results.json").read_text())
    assert len(results["experiments"]) == 11
    assert not [r["key"] for r in results["experiments"] if r.get("error")]
    md = (quick_demo / "report.md").read_text()
    for cost in COSTS:
        assert f"| {cost} | paper |" in md and f"| {cost} | recovery |" in md
    for target in TARGETS:
        assert f"| {target} | paper |" in md and f"| {target} | aligned |" in md
    # Every run is checked by the independent checker and is feasible.
    for r in results["experiments"]:
        assert r["summary"]["max_constraint_violation"] <= 1e-6, r["key"]


def test_sigterm_then_resume_finishes_the_demo(tmp_path: Path) -> None:
    """End a real demo with SIGTERM after two experiments; --resume reuses them and finishes."""
    import signal
    import time

    out = tmp_path / "demo"
    args = [sys.executable, "-m", "larkit", "demo", "--quick", "--no-render", "--jobs", "1", "--out", str(out)]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        try:
            if len(json.loads((out / "results.json").read_text())["experiments"]) >= 2:
                break
        except (OSError, json.JSONDecodeError, KeyError):
            pass
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) == 130
    assert "continue with --resume" in (proc.stdout.read() if proc.stdout else "")
    first = json.loads((out / "results.json").read_text())
    finished = {r["key"] for r in first["experiments"]}
    assert 2 <= len(finished) < 11
    assert "Status: running" in (out / "report.md").read_text()
    rc = subprocess.run([*args, "--resume"], capture_output=True, text=True, timeout=600)
    assert rc.returncode == 0, rc.stdout + rc.stderr
    final = json.loads((out / "results.json").read_text())
    assert len(final["experiments"]) == 11 and not [r for r in final["experiments"] if r.get("error")]
    reused = {r["key"] for r in final["experiments"] if r["wall_s"] == 0.0}
    assert finished <= reused
    assert all(r["summary"]["complete"] for r in final["experiments"])
    assert "Status: complete" in (out / "report.md").read_text()
