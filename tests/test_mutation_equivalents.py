"""The mutation harness's list of equivalent mutants (issue 22) stays well-formed: each file
names a module of ``benchmarks/mutation.py``, each entry a mutant of that module's sources
with a reason, and no mutant is listed twice."""

from __future__ import annotations

import fnmatch
import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import mutation  # noqa: E402

NAME = re.compile(r"^larkit(\.[a-z_0-9]+)+\.x(ǁ\w+ǁ)?_?\w+__mutmut_\d+$")


def _source_module(path: str) -> str:
    return path.removeprefix("src/").removesuffix(".py").replace("/", ".")


def test_every_equivalent_names_a_mutant_of_its_module_with_a_reason() -> None:
    modules = {m.name: m for m in mutation.MODULES}
    files = sorted(mutation.EQUIVALENTS.glob("*.toml"))
    assert files, "no equivalents files"
    seen: dict[str, str] = {}
    for path in files:
        assert path.stem in modules, f"{path.name}: not a module of benchmarks/mutation.py"
        sources = {_source_module(s) for pat in modules[path.stem].sources for s in [pat]}
        entries = tomllib.loads(path.read_text())["equivalent"]
        assert entries, f"{path.name}: empty"
        for name, reason in entries.items():
            assert NAME.match(name), f"{path.name}: {name!r} is not a mutmut mutant name"
            owner = name.split(".x")[0]
            assert any(fnmatch.fnmatch(owner, s) for s in sources), f"{path.name}: {name} is not in {sorted(sources)}"
            assert len(reason.split()) >= 5, f"{path.name}: {name}: the reason is too short to judge"
            assert name not in seen, f"{name} listed in {seen.get(name)} and {path.name}"
            seen[name] = path.name
    assert mutation.load_equivalents().keys() == seen.keys()


def test_the_docs_hold_the_generated_mutation_tables() -> None:
    """docs/testing.md's tables and equivalents come from docs/results/mutation/ and the
    equivalents files: regenerate with ``benchmarks/mutation_report.py --write docs/testing.md``."""
    import mutation_report

    text = (ROOT / "docs" / "testing.md").read_text()
    _, _, rest = text.partition(mutation_report.BEGIN)
    block, _, _ = rest.partition(mutation_report.END)
    assert mutation_report.BEGIN + block + mutation_report.END == mutation_report.block(), (
        "docs/testing.md is stale: run benchmarks/mutation_report.py --write docs/testing.md"
    )
