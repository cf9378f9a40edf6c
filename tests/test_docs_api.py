"""The code blocks of docs/api.md run, in order, in one namespace (the page cannot drift from the API)."""

from __future__ import annotations

import re
from pathlib import Path

DOC = Path(__file__).parent.parent / "docs" / "api.md"


def test_docs_api_code_blocks_run(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) >= 8
    namespace: dict[str, object] = {}
    for i, code in enumerate(blocks):
        exec(compile(code, f"{DOC}:block{i}", "exec"), namespace)  # our own docs
    assert list(tmp_path.iterdir()) == []  # the API wrote nothing where it was not asked to
