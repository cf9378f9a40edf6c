"""Before/after mutation table per source file, from ``benchmarks/mutation.py --json`` outputs.

``--before`` is a full run of a module (every mutant's status; a stopped run's
``mutants/`` directory gives the mutants it reached, the score is over those); each ``--recheck`` a run
with ``--mutant`` of that run's survivors against the newer tests (statuses of those
mutants only). A mutant's "after" status is its last re-check's, else its "before" one
(``mutation_report.merge_runs``);
survivors listed in ``tests/mutation_equivalents/*.toml`` count as equivalent. Prints a
Markdown table (docs/testing.md)::

    .venv/bin/python benchmarks/mutation_table.py --before out/mut-core-before.json \\
        --recheck out/mut-core-recheck.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from mutation import load_equivalents

CAUGHT = ("killed", "timeout", "segfault")


def _file_of(name: str) -> str:
    return name.split(".x_")[0] if ".x_" in name else name.rsplit(".", 1)[0]


#: mutmut 3's exit codes in its ``.meta`` files (``None``: not run yet).
_EXIT = {0: "survived", 1: "killed", 33: "no tests", 34: "skipped", 35: "suspicious", 36: "timeout", -24: "timeout"}


def _statuses(path: Path, key: str) -> dict[str, str]:
    """Statuses from a ``--json`` output, or from the ``.meta`` files of a scratch copy's
    ``mutants/`` tree (a run stopped before its end: unrun mutants are "not checked")."""
    out: dict[str, str] = {}
    if path.is_dir():
        for meta in sorted(path.rglob("*.py.meta")):
            for name, code in json.loads(meta.read_text())["exit_code_by_key"].items():
                out[name] = "not checked" if code is None else _EXIT.get(code, "segfault" if code < 0 else "suspicious")
        return out
    for result in json.loads(path.read_text())["results"]:
        # a full run holds "status"; a --mutant run (a part of a module) "recheck": either is a before
        other = "recheck" if key == "status" else "status"  # a full run serves as a re-check of every mutant
        out.update(result.get(key) or result.get(other) or {})
    return out


def _pct(x: float) -> str:
    return "–" if x != x else f"{100 * x:.1f} %"  # nan: nothing run


def rows(before: dict[str, str], after: dict[str, str], equivalents: dict[str, str]) -> list[dict[str, object]]:
    files = sorted({_file_of(n) for n in before})
    out = []
    for f in files:
        names = [n for n in before if _file_of(n) == f]
        b_killed = sum(before[n] in CAUGHT for n in names)
        a = {n: after.get(n, before[n]) for n in names}
        a_killed = sum(s in CAUGHT for s in a.values())
        equiv = sum(s == "survived" and n in equivalents for n, s in a.items())
        left = [
            n
            for n, s in a.items()
            if s not in CAUGHT and s != "not checked" and not (s == "survived" and n in equivalents)
        ]
        b_run = sum(before[n] != "not checked" for n in names)
        a_unrun = sum(st == "not checked" for st in a.values())
        out.append(
            {
                "file": f,
                "mutants": len(names),
                "before_run": b_run,
                "before_killed": b_killed,
                "before_score": b_killed / b_run if b_run else float("nan"),
                "after_killed": a_killed,
                "equivalent": equiv,
                "left": left,
                "after_not_run": a_unrun,
                "after_score": (a_killed + equiv) / len(names),
            }
        )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--before", type=Path, action="append", required=True, help="a full run's --json output (or a mutants/ dir)"
    )
    ap.add_argument("--recheck", type=Path, action="append", default=[], help="a --mutant run's --json output")
    ap.add_argument("--list-left", action="store_true", help="print the mutants neither killed nor explained")
    args = ap.parse_args(argv)
    from mutation_report import merge_runs  # the report's merge rules (it imports _statuses from here)

    before, after = merge_runs(args.before, args.recheck)
    table = rows(before, after, load_equivalents())
    head = ["file", "mutants", "before: run", "before: killed", "before: score", "after: killed", "after: equivalent"]
    print("| " + " | ".join([*head, "after: left", "after: not run", "after: score"]) + " |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in table:
        print(
            f"| `{r['file']}` | {r['mutants']} | {r['before_run']} | {r['before_killed']} "
            f"| {_pct(float(r['before_score']))} "
            f"| {r['after_killed']} | {r['equivalent']} | {len(r['left'])} | {r['after_not_run']} "
            f"| {_pct(float(r['after_score']))} |"
        )
    if args.list_left:
        for r in table:
            for n in r["left"]:  # type: ignore[union-attr]
                print(f"    left: {n} ({after.get(n, before[n])})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
