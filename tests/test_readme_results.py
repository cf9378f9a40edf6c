"""The README's results table is generated from a demo's results.json, not pasted (issue 14, item 5)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from larkit.errors import InputError
from larkit.results_table import BEGIN, END, readme_block, replace_block

ROOT = Path(__file__).parents[1]
RESULTS = ROOT / "docs" / "results" / "demo-results.json"


def _readme_block() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    i, j = text.index(BEGIN), text.index(END)
    return text[i : j + len(END)]


def test_readme_table_is_the_generated_one() -> None:
    results = json.loads(RESULTS.read_text(encoding="utf-8"))
    assert _readme_block() == readme_block(results)


def test_the_claims_follow_the_data() -> None:
    results = json.loads(RESULTS.read_text(encoding="utf-8"))
    block = readme_block(results)
    loco = {(r["variant"], r["method"]): r["summary"] for r in results["experiments"] if r["kind"] == "locomotion"}
    for (cost, method), s in loco.items():
        assert sum(s["steps_by_cost"].values()) == s["steps"], (cost, method)  # every commanded step counted once
        if method == "paper":
            assert set(s["steps_by_cost"]) == {cost}  # without recovery the cost is never switched
    assert "every run completes" in block and all(s["completed"] for (c, m), s in loco.items() if m == "recovery")
    # change the data and the sentence changes with it
    broken = json.loads(json.dumps(results))
    for r in broken["experiments"]:
        if r["method"] == "recovery":
            r["summary"]["completed"] = False
            break
    assert "not every run completes" in readme_block(broken)
    with pytest.raises(InputError, match="cannot build the README table"):
        readme_block({"experiments": [{"kind": "locomotion"}]})
    with pytest.raises(InputError, match="no results block"):
        replace_block("no markers here", block)


@pytest.mark.slow
def test_a_fresh_demo_reproduces_the_readme_table(tmp_path: Path) -> None:
    """The headline results in one run: min-rate and sparse stuck, formation completes, every cost
    completes with recovery, the morph distances; all as the committed results.json says."""
    out = tmp_path / "demo"
    proc = subprocess.run(
        [sys.executable, "-m", "larkit", "demo", "--no-render", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=3600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    fresh = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert readme_block(fresh) == readme_block(json.loads(RESULTS.read_text(encoding="utf-8")))


def test_both_tables_follow_the_data() -> None:
    """Issue 21: the paper-faithful rows and the sound-default rows are separate tables; the
    sigma, force and physics columns come from each run's soundness and physics entries."""
    results = json.loads(RESULTS.read_text(encoding="utf-8"))
    block = readme_block(results)
    paper_at = block.index("Paper-faithful runs")
    sound_at = block.index("Under the sound defaults (")
    assert paper_at < sound_at
    assert ", sound defaults |" not in block[paper_at:sound_at] and ", sound defaults |" in block[sound_at:]
    changed = json.loads(json.dumps(results))
    for r in changed["experiments"]:
        if r["kind"] == "locomotion" and r["method"] == "sound":
            r["physics"] = {"verdict": "follows"}
            r["soundness"]["sigma_h_min_held"] = 0.0123
            r["soundness"]["sigma_r_min_held"] = 0.0456
    new = readme_block(changed)
    assert "| follows |" in new and "0.012 / 0.046" in new and "over the poses the robot stands in" in new
    # the physics column says so when a run has no replay, and only then
    s_runs = [
        r for r in results["experiments"] if r["kind"] == "locomotion" and r["method"] in ("paper", "recovery", "sound")
    ]
    has_physics = all("physics" in r for r in s_runs)
    assert ("not in this results file" in block) is not has_physics and "not in this results file" not in new
    bare = json.loads(json.dumps(results))
    for r in bare["experiments"]:
        r.pop("physics", None)
    assert "not in this results file" in readme_block(bare)
    # which costs complete under the sound defaults follows the data too
    sound = [r for r in results["experiments"] if r["kind"] == "locomotion" and r["method"] == "sound"]
    if all(r["summary"]["completed"] for r in sound):
        assert "every cost completes the S" in block
    stalled = json.loads(json.dumps(results))
    for r in stalled["experiments"]:
        if r["kind"] == "locomotion" and r["method"] == "sound" and r["variant"] == "formation":
            r["summary"].update(completed=False, stop_reason="max_steps", steps=3000)
    assert "these do not: formation (max_steps at step 3000" in readme_block(stalled)
