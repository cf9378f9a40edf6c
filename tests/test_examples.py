"""Every script in examples/ runs and exits cleanly; the API examples (issue 13 item 6) say what they did."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.py"))

#: The scripts of issue 13 item 6, each with a fragment of what it must print.
API_EXAMPLES = {
    "step_by_hand.py": "contacts held",
    "waypoints_com_path.py": "wrote com_path.png",
    "morph_point_cloud.py": "Chamfer",
    "custom_objective.py": "calm-rates: completed",
    "custom_control_loop.py": "reached the goal",
}


def test_the_api_examples_exist() -> None:
    assert set(API_EXAMPLES) <= {p.name for p in EXAMPLES}


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_runs(script: Path, tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip()
    if script.name in API_EXAMPLES:
        assert API_EXAMPLES[script.name] in proc.stdout, proc.stdout
    if script.name == "waypoints_com_path.py":
        assert (tmp_path / "com_path.png").stat().st_size > 0
