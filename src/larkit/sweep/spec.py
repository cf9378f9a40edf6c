"""A sweep specification (TOML) checked against the task's own command line, expanded into runs.

A spec names a task (a ``larkit`` subcommand), options fixed for every run, a grid whose
product gives the runs, explicit ``[[case]]`` tables, and optionally seeds. Keys are the
task's long CLI options without the dashes (``max-steps`` or ``max_steps``); the task's
positional arguments (``robot``) are keys too. Every run's command line is parsed by the
task's own argparse parser before anything starts, so a spec that would fail in a run
fails at once, with one line naming the spec, the key and the problem.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError

__all__ = ["TASKS", "Run", "SweepSpec", "TaskInfo", "available_tasks", "load_spec", "parse_spec"]

#: Options the sweep sets itself: a spec may not give them.
_RESERVED = frozenset({"out", "resume", "quiet", "help"})
_TOP_KEYS = frozenset({"task", "seeds", "fixed", "grid", "case"})


@dataclass(frozen=True)
class TaskInfo:
    """What a sweep needs to know of a task beyond its argparse parser.

    Attributes
    ----------
    required : tuple of str
        Keys every run must give (positional arguments that argparse leaves optional).
    metrics : tuple of str
        The summary scalars drawn against the swept parameters; empty: every numeric one.
    """

    required: tuple[str, ...] = ()
    metrics: tuple[str, ...] = ()


#: The tasks a sweep can run. A task is accepted only when its CLI command exists, so a
#: command another branch adds (plan, simulate) becomes sweepable when it is merged.
TASKS: dict[str, TaskInfo] = {
    "locomote": TaskInfo(
        required=("robot",),
        metrics=("completed", "waypoints_reached", "com_path_rms_error_m", "com_path_max_error_m", "rolls"),
    ),
    "morph": TaskInfo(
        required=("robot", "target"),
        metrics=("chamfer_distance", "hausdorff_distance", "energy_final", "converged", "iterations"),
    ),
    "plan": TaskInfo(required=()),
    "simulate": TaskInfo(required=()),
}


@dataclass(frozen=True)
class Run:
    """One run of a sweep.

    Attributes
    ----------
    run_id : str
        A stable name derived from the task and the parameters (the run's folder name).
    params : dict
        Every option of this run (fixed, grid and case values), keys with underscores.
    swept : dict
        The values of the swept keys only (grid, case and seed): the table's parameter columns.
    seed : int or None
    argv : tuple of str
        The task's command line without ``--out`` (the engine adds it).
    """

    run_id: str
    params: dict[str, Any]
    swept: dict[str, Any]
    seed: int | None
    argv: tuple[str, ...]


@dataclass(frozen=True)
class SweepSpec:
    task: str
    source: str
    runs: list[Run]
    swept_keys: tuple[str, ...]
    info: TaskInfo = field(default_factory=TaskInfo)
    resumable: bool = False  # the task has --resume DIR: an interrupted run is continued


def available_tasks(parser: argparse.ArgumentParser | None = None) -> dict[str, argparse.ArgumentParser]:
    """The sweepable tasks whose CLI command exists, with their argparse parsers."""
    from ..cli import build_parser

    parser = parser or build_parser()
    subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {name: p for name, p in subs.choices.items() if name in TASKS}


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a TOML sweep spec.

    Raises
    ------
    InputError
        The file cannot be read or parsed, or names an unknown task or option, a value of
        the wrong type, or an empty grid.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read the sweep spec ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    return parse_spec(data, source=str(path))


def parse_spec(data: dict[str, Any], source: str = "spec") -> SweepSpec:
    """Check a spec already read from TOML and expand it into runs (see :func:`load_spec`)."""
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise InputError(f"{source}: unknown top-level key {unknown[0]!r} (expected task, seeds, fixed, grid, case)")
    task = data.get("task")
    tasks = available_tasks()
    if not isinstance(task, str) or task not in tasks:
        raise InputError(f"{source}: task {task!r} is not a sweepable task (available: {', '.join(sorted(tasks))})")
    parser = tasks[task]
    options = _task_options(parser)
    info = TASKS[task]
    where = f"{source}: "

    fixed = _table(data.get("fixed", {}), f"{where}[fixed]")
    grid = _table(data.get("grid", {}), f"{where}[grid]")
    cases_raw = data.get("case", [])
    if not isinstance(cases_raw, list) or not all(isinstance(c, dict) for c in cases_raw):
        raise InputError(f"{where}[[case]] must be an array of tables")
    cases = [_table(c, f"{where}[[case]] {i + 1}") for i, c in enumerate(cases_raw)]

    for key, values in grid.items():
        if not isinstance(values, list):
            raise InputError(f"{where}[grid] {key}: expected a list of values, got {_tname(values)}")
        if not values:
            raise InputError(f"{where}[grid] {key}: empty list (the grid would have no runs)")
    if "grid" in data and not grid and not cases:
        raise InputError(f"{where}[grid] is empty (no runs)")
    seeds = data.get("seeds")
    if seeds is not None:
        if not isinstance(seeds, list) or not seeds or not all(_is_int(s) for s in seeds):
            raise InputError(f"{where}seeds: expected a non-empty list of integers")
        if "seed" not in options:
            raise InputError(f"{where}seeds: task {task} has no --seed option")
    for name, table in [("[fixed]", fixed), ("[grid]", grid)] + [(f"[[case]] {i + 1}", c) for i, c in enumerate(cases)]:
        for key in table:
            if key in _RESERVED:
                raise InputError(f"{where}{name} {key}: set by the sweep itself, cannot be given")
            if key not in options:
                raise InputError(f"{where}{name} {key}: task {task} has no option --{key.replace('_', '-')}")
            if key == "seed" and seeds is not None:
                raise InputError(f"{where}{name} seed: give seeds or a seed option, not both")
    overlap = sorted(set(fixed) & set(grid))
    if overlap:
        raise InputError(f"{where}{overlap[0]}: in both [fixed] and [grid]")

    grid_keys = list(grid)
    combos = [dict(zip(grid_keys, values, strict=True)) for values in itertools.product(*grid.values())]
    if not grid and cases:
        combos = []
    points = combos + cases
    if not points:
        points = [{}]  # fixed options only: one run (per seed)
    swept_keys = list(grid_keys)
    for c in cases:
        swept_keys += [k for k in c if k not in swept_keys]
    runs: list[Run] = []
    seen: set[str] = set()
    for point in points:
        for seed in seeds if seeds is not None else [None]:
            params = {**fixed, **point}
            if seed is not None:
                params["seed"] = seed
            for key in info.required:
                if key not in params:
                    raise InputError(f"{where}{key}: required by task {task} (in [fixed], [grid] or [[case]])")
            argv = _argv(task, parser, options, params, where)
            if "quiet" in options:
                argv = (*argv, "--quiet")
            run_id = _run_id(task, params)
            if run_id in seen:
                raise InputError(f"{where}two runs have the same options {json.dumps(params, sort_keys=True)}")
            seen.add(run_id)
            swept = {k: point.get(k, fixed.get(k)) for k in swept_keys}
            runs.append(Run(run_id, params, swept, seed, argv))
    return SweepSpec(
        task=task, source=source, runs=runs, swept_keys=tuple(swept_keys), info=info, resumable="resume" in options
    )


def _table(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise InputError(f"{where}: expected a table, got {_tname(value)}")
    out: dict[str, Any] = {}
    for key, v in value.items():
        norm = key.replace("-", "_")
        if norm in out:
            raise InputError(f"{where} {key}: given twice (dashes and underscores name the same option)")
        out[norm] = v
    return out


def _task_options(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    """Each option of a task by key: long options and positional arguments."""
    options: dict[str, argparse.Action] = {}
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        if not action.option_strings:
            options[action.dest] = action
            continue
        longs = [s for s in action.option_strings if s.startswith("--")]
        if longs:
            options[longs[0][2:].replace("-", "_")] = action
    return options


def _argv(
    task: str, parser: argparse.ArgumentParser, options: dict[str, argparse.Action], params: dict, where: str
) -> tuple[str, ...]:
    """The task's command line for ``params`` (positionals in the parser's order), parsed once to check it."""
    optional: list[str] = []
    for key, value in params.items():
        action = options[key]
        what = f"{where}{key} = {value!r}"
        if action.nargs == 0:  # a flag
            if not isinstance(value, bool):
                raise InputError(f"{what}: expected true or false, got {_tname(value)}")
            if value:
                optional.append(action.option_strings[-1])
            continue
        if action.option_strings:
            flag = next(s for s in action.option_strings if s.startswith("--"))
            optional += [flag, _option_text(action, value, what)]
    order = [a.dest for a in parser._actions if not a.option_strings and a.dest in params]
    positional = [_option_text(options[d], params[d], f"{where}{d}") for d in order]
    argv = (task, *positional, *optional)
    _parse_check(parser, argv[1:], where)
    return argv


def _option_text(action: argparse.Action, value: Any, what: str) -> str:
    kind = action.type
    if kind is int:
        if not _is_int(value):
            raise InputError(f"{what}: expected an integer, got {_tname(value)}")
        return str(value)
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"{what}: expected a number, got {_tname(value)}")
        if not math.isfinite(value):
            raise InputError(f"{what}: must be finite")
        return repr(float(value))
    if not isinstance(value, str):
        raise InputError(f"{what}: expected a string, got {_tname(value)}")
    if action.choices is not None and value not in action.choices:
        raise InputError(f"{what}: expected one of {', '.join(map(str, action.choices))}")
    return value


def _parse_check(parser: argparse.ArgumentParser, args: tuple[str, ...], where: str) -> None:
    """Parse with the task's own parser, turning its exit into one InputError line."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            parser.parse_args(list(args))
    except SystemExit:
        lines = [ln for ln in err.getvalue().strip().splitlines() if ln.strip()]
        message = lines[-1].split("error: ", 1)[-1] if lines else "rejected by the task's parser"
        raise InputError(f"{where}{message} (in: {' '.join(args)})") from None


def _run_id(task: str, params: dict[str, Any]) -> str:
    """A stable folder name: readable values where short, a hash for uniqueness."""
    canon = json.dumps({"task": task, **params}, sort_keys=True, default=str)
    return hashlib.sha256(canon.encode()).hexdigest()[:12]


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _tname(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "a list"}.get(
        type(value), "a table" if isinstance(value, dict) else type(value).__name__
    )
