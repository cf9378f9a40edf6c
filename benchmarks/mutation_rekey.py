"""Re-key a module's listed equivalent mutants after an edit renumbered them (issue 22).

mutmut numbers mutants per function, so an edit of a function renames the mutants after
the edited line. This script generates the mutants of the old and the new source with
mutmut's own generator (no test run, ~25 s for ``qp/schur.py``), matches each listed
equivalent to the new mutant with the same diff, and prints the mapping; ``--write``
rewrites the names (and "mutant N" references in the reasons of the same function).
A listed name whose diff matches no new mutant, or several, is reported for a human.

    .venv/bin/python benchmarks/mutation_rekey.py --module qp-schur --old-rev main~1 [--write]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tomllib
from collections import defaultdict
from difflib import unified_diff
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EQUIVALENTS = ROOT / "tests" / "mutation_equivalents"


def mutant_diffs(path: str, code: str) -> dict[str, str]:
    """Mutant name (``larkit.<module>.<mangled>__mutmut_N``) -> its changed lines."""
    import libcst as cst
    from mutmut.mutation.diff_apply import read_mutant_function, read_original_function
    from mutmut.mutation.file_mutation import mutate_file_contents

    prefix = path.removeprefix("src/").removesuffix(".py").replace("/", ".") + "."
    mutated = mutate_file_contents(path, code)
    module = cst.parse_module(mutated.code)
    out = {}
    for name in mutated.mutant_names:
        funcs = (read_original_function(module, name), read_mutant_function(module, name))
        orig, mut = (cst.Module([f]).code.strip() for f in funcs)
        diff = unified_diff(orig.split("\n"), mut.split("\n"), lineterm="", n=2)
        # 2 lines of context (two "break" -> "return" mutants differ only there), no hunk
        # headers (their line numbers move with the edit)
        out[prefix + name] = "\n".join(ln for ln in list(diff)[2:] if not ln.startswith("@@"))
    return out


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import mutation

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--module", required=True, help="a module of benchmarks/mutation.py")
    ap.add_argument("--old-rev", required=True, help="the git revision the listed names refer to")
    ap.add_argument("--write", action="store_true", help="rewrite the module's equivalents file")
    args = ap.parse_args(argv)
    mod = next((m for m in mutation.MODULES if m.name == args.module), None)
    if mod is None:
        print(f"mutation_rekey: no module {args.module!r}", file=sys.stderr)
        return 2
    old: dict[str, str] = {}
    new: dict[str, str] = {}
    for src in mutation._files(mod.sources):
        code_old = subprocess.run(
            ["git", "show", f"{args.old_rev}:{src}"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout
        old.update(mutant_diffs(src, code_old))
        new.update(mutant_diffs(src, (ROOT / src).read_text()))
    by_diff: dict[str, list[str]] = defaultdict(list)
    for name, diff in new.items():
        by_diff[diff].append(name)
    path = EQUIVALENTS / f"{args.module}.toml"
    listed = tomllib.loads(path.read_text())["equivalent"]
    rename: dict[str, str] = {}
    bad = 0

    def changed(d: str) -> str:
        return "\n".join(ln for ln in d.splitlines() if ln[:1] in "+-")

    by_change: dict[str, list[str]] = defaultdict(list)
    for name, diff in new.items():
        by_change[changed(diff)].append(name)
    for name in listed:
        match = by_diff.get(old.get(name, "\0"), [])
        if not match:  # the edit touched the context: the changed lines alone, if unique
            match = by_change.get(changed(old.get(name, "\0")), [])
        if len(match) != 1:
            print(f"  {name}: {len(match)} new mutants with its diff: check by hand")
            bad += 1
        elif match[0] != name:
            rename[name] = match[0]
            print(f"  {name} -> {match[0].rpartition('__mutmut_')[2]}")
    print(f"{len(listed)} listed, {len(rename)} renamed, {len(listed) - len(rename) - bad} unchanged, {bad} unmatched")
    if args.write and rename:
        text = path.read_text()
        lines = []
        for line in text.splitlines(keepends=True):
            m = re.match(r'"([^"]+)" = ', line)
            if m:
                func = m.group(1).rpartition("__mutmut_")[0]
                num = {k.rpartition("__mutmut_")[2]: v.rpartition("__mutmut_")[2] for k, v in rename.items()
                       if k.startswith(func + "__")}  # fmt: skip
                if num:  # the name, and "mutant N" in the reason when N is of the same function

                    def sub(g: re.Match[str], num: dict[str, str] = num) -> str:
                        return g.group(1) + num.get(g.group(2), g.group(2))

                    reason = re.sub(r"(mutants? )(\d+)", sub, line[m.end() :])
                    line = f'"{rename.get(m.group(1), m.group(1))}" = {reason}'
            lines.append(line)
        path.write_text("".join(lines))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
