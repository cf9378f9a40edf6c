"""A reduced demo end to end: every section, every figure and viewer it names exists."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import start_paused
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
    n = len(plan_experiments(DemoSettings(out=out, quick=True)))
    assert f"[{n}/{n}]" in proc.stdout  # progress is shown as experiments finish
    return out


def test_plan_covers_the_papers_experiments() -> None:
    plan = plan_experiments(DemoSettings(out=Path("x")))
    keys = {e.key for e in plan}
    assert {f"locomotion/{c}-{m}" for c in COSTS for m in ("paper", "recovery")} <= keys
    assert {f"morph/{t}-{m}" for t in TARGETS for m in ("paper", "aligned")} <= keys
    paper_runs = [e for e in plan if e.kind == "locomotion" and e.method == "paper"]
    assert all("--no-recovery" in e.args for e in paper_runs)
    # the paper-faithful runs have the sound guard off; 'sound' runs with the default guard
    loco = [e for e in plan if e.kind == "locomotion"]
    assert {e.key for e in loco if e.method == "sound"} == {f"locomotion/{c}-sound" for c in COSTS}
    for e in loco:
        off = "--min-sigma" in e.args and e.args[e.args.index("--min-sigma") + 1] == "0"
        assert off == (e.method != "sound"), e.key


def test_report_has_every_section_and_every_file_it_names(quick_demo: Path) -> None:
    md = (quick_demo / "report.md").read_text()
    html = (quick_demo / "report.html").read_text()
    for section in REPORT_SECTIONS:
        assert f"## {section}" in md and f"<h2>{section}</h2>" in html
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    links = re.findall(r"- \[[^\]]*\]\(([^)]+)\)", md)
    assert len(figures) >= 1 + 9 * 3 + 4 * 2  # combined Fig. 4, per-run Fig. 3-5 and Fig. 7 + history
    assert any(f.endswith(".html") for f in links) and any(f.endswith(".gif") for f in links)
    for ref in figures + links:
        assert (quick_demo / ref).is_file(), ref
    assert set(re.findall(r"src='([^']+)'", html)) == set(figures)
    # the planning section links its run's viewer, which draws the scene's obstacles
    planning = md.split("## Planning", 1)[1].split("\n## ", 1)[0]
    (viewer,) = [f for f in re.findall(r"- \[[^\]]*\]\(([^)]+)\)", planning) if f.endswith(".html")]
    from larkit.outputs.html import read_viewer_data

    doc = read_viewer_data(quick_demo / viewer)
    assert doc["scene_name"] == "wall-gap" and [o["type"] for o in doc["obstacles"]] == ["box", "box"]


def test_results_table_has_every_run(quick_demo: Path) -> None:
    results = json.loads((quick_demo / "results.json").read_text())
    assert len(results["experiments"]) == len(plan_experiments(DemoSettings(out=quick_demo, quick=True)))
    assert not [r["key"] for r in results["experiments"] if r.get("error")]
    md = (quick_demo / "report.md").read_text()
    for cost in COSTS:
        assert f"| {cost} | paper |" in md and f"| {cost} | recovery |" in md and f"| {cost} | sound |" in md
    for target in TARGETS:
        assert f"| {target} | paper |" in md and f"| {target} | aligned |" in md
    assert "| forces |" in md and "| force-limits |" in md  # the Forces section's table
    # Every run is checked by the independent checker and is feasible.
    for r in results["experiments"]:
        assert r["summary"]["max_constraint_violation"] <= 1e-6, r["key"]
    # Each locomotion run carries its soundness; a guarded run stays above its floor.
    for r in results["experiments"]:
        if r["kind"] == "locomotion":
            snd = r["soundness"]
            assert snd["sigma_h_min"] > 0 and snd["sigma_r_min"] > 0, r["key"]
            if r["method"] == "sound":  # the poses it stands in (not those it tips from) keep the floor
                floor = r["summary"]["min_sigma"]
                assert floor > 0 and min(snd["sigma_h_min_held"], snd["sigma_r_min_held"]) >= floor, r["key"]
                assert r["summary"]["guards"]["sigma"] == floor
            else:
                assert r["summary"]["min_sigma"] is None, r["key"]
            if r["method"] in ("paper", "recovery", "sound"):  # each S run has its own MuJoCo verdict
                assert r["physics"]["verdict"] in ("follows", "diverges"), (r["key"], r["physics"])
    # The report shows both tables: the paper-faithful runs and those under the sound defaults.
    i = md.index("## Both pictures")
    both = md[i : md.index("## ", i + 3)]
    for cost in COSTS:
        assert f"{cost}" in both and "sound defaults" in both


def test_sigterm_then_resume_finishes_the_demo(tmp_path: Path) -> None:
    """End a real demo with SIGTERM after two experiments; --resume reuses them and finishes."""
    import signal

    out = tmp_path / "demo"
    args = [sys.executable, "-m", "larkit", "demo", "--quick", "--no-render", "--jobs", "1", "--out", str(out)]
    # With one job the experiments run in plan order; the third pauses at its 3rd frame
    # until signalled, so exactly two are finished whatever the machine's speed.
    third = plan_experiments(DemoSettings(out=out))[2]
    where = f"{third.out.parent.name}/{third.out.name}/"
    proc = start_paused(args, tmp_path / "paused", 3, only_in=where, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    proc.send_signal(signal.SIGTERM)
    try:
        rc = proc.wait(timeout=120)
    except subprocess.TimeoutExpired:  # say where it is stuck (SIGUSR1: every thread's stack), then stop it
        proc.send_signal(signal.SIGUSR1)
        try:
            said = proc.communicate(timeout=10)[0]
        except subprocess.TimeoutExpired:
            proc.kill()
            said = proc.communicate()[0]
        text = said.decode(errors="replace")
        raise AssertionError(f"the demo did not end within 120 s of SIGTERM; it printed:\n{text[-6000:]}") from None
    assert rc == 130
    assert b"continue with --resume" in (proc.stdout.read() if proc.stdout else b"")
    first = json.loads((out / "results.json").read_text())
    finished = {r["key"] for r in first["experiments"]}
    n = len(plan_experiments(DemoSettings(out=out, quick=True)))
    assert len(finished) == 2 and third.key not in finished
    assert "Status: running" in (out / "report.md").read_text()
    rc = subprocess.run([*args, "--resume"], capture_output=True, text=True, timeout=600)
    assert rc.returncode == 0, rc.stdout + rc.stderr
    final = json.loads((out / "results.json").read_text())
    assert len(final["experiments"]) == n and not [r for r in final["experiments"] if r.get("error")]
    reused = {r["key"] for r in final["experiments"] if r["wall_s"] == 0.0}
    assert finished <= reused
    assert all(r["summary"]["complete"] for r in final["experiments"])
    assert "Status: complete" in (out / "report.md").read_text()


def test_report_has_the_speed_table(quick_demo: Path) -> None:
    """The MuJoCo replays of the S: one row per speed factor, each with a verdict, in the report."""
    speed = json.loads((quick_demo / "results.json").read_text())["speed"]
    assert "error" not in speed, speed.get("error")
    assert [r["speed_factor"] for r in speed["rows"]] == [1.0, 8.0]
    assert all(r["verdict"] in ("follows", "diverges") for r in speed["rows"])
    md = (quick_demo / "report.md").read_text()
    assert "## How fast can this plan be run?" in md and "speed/speed.png" in md
    assert (quick_demo / "speed" / "speed.png").is_file()
