"""The demo's report: ``report.md`` and ``report.html`` from the demo's results.

Both are written from one list of sections, so they always hold the same tables and
figures. Figures are referenced by relative path, so the output folder can be moved.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

from .runio import write_text_atomic
from .tolerances import TOL

__all__ = ["REPORT_SECTIONS", "write_report"]

#: The section with the two locomotion tables (issue 21).
BOTH_PICTURES = "Both pictures: paper-faithful and under the sound defaults"

REPORT_SECTIONS = (
    "Robot",
    "Locomotion",
    BOTH_PICTURES,
    "Forces",
    "Shape morphing",
    "How fast can this plan be run?",
    "Animations and viewers",
    "Reproducibility",
)


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        return f"{v:.{digits}g}" if abs(v) < 1e4 else f"{v:.0f}"
    return str(v)


def _figures(folder: Path, root: Path) -> list[str]:
    return [str(p.relative_to(root)) for p in sorted(folder.glob("*.png"))] if folder.exists() else []


def _combined_com_figure(out: Path, results: dict[str, Any]) -> str | None:
    """Fig. 4 with every locomotion run on one plot."""
    from .outputs.figures import plot_com_paths
    from .trajectory import load_trajectory

    trajs, waypoints = {}, None
    for r in results["experiments"]:
        p = Path(r.get("out", "")) / "trajectory.npz"
        if r["kind"] == "locomotion" and p.exists():
            try:
                t = load_trajectory(p)
            except Exception:  # a run killed mid-write: skip it in the combined figure
                continue
            trajs[f"{r['variant']} ({r['method']})"] = t
            if waypoints is None and getattr(t, "waypoints", None) is not None:
                waypoints = t.waypoints
    if not trajs:
        return None
    path = out / "fig4_com_paths_all.png"
    try:
        plot_com_paths(trajs, waypoints, path)
    except Exception:
        return None
    return path.name


def _sections(
    out: Path, results: dict[str, Any], paper: dict[tuple[str, str], str], complete: bool
) -> list[tuple[str, list]]:
    robot = results["robot"]
    exps = results["experiments"]
    sections: list[tuple[str, list]] = []
    rows = [
        ["vertices", robot["n_vertices"]],
        ["actuators", robot["n_edges"]],
        ["rank of R", f"{robot['rank']} (3n − 6 = {robot['required_rank']})"],
        ["infinitesimally rigid", robot["infinitesimally_rigid"]],
        ["minimally rigid", robot["minimally_rigid"]],
        ["self-stresses (redundant actuators)", robot["n_self_stresses"]],
        ["flexes", robot["n_flexes"]],
        ["controllable (Prop. 2)", robot["controllable"]],
        ["smallest singular value of R", robot.get("sigma_min")],
        ["actuator limits", f"{robot['min_length']:g}–{robot['max_length']:g} m, diameter {robot['diameter']:g} m"],
    ]
    sections.append(
        (
            "Robot",
            [
                (
                    "p",
                    f"{robot['name']}: the paper's 34-vertex, 108-actuator pyramid (construction in docs/robots.md).",
                ),
                ("table", ["property", "value"], [[k, _fmt(v, 4)] for k, v in rows]),
            ],
        )
    )
    loco = [r for r in exps if r["kind"] == "locomotion"]
    table = []
    for r in loco:
        s = r.get("summary") or {}
        table.append(
            [
                r["variant"],
                r["method"],
                _fmt(s.get("completed")) if s else "failed",
                f"{s.get('waypoints_reached', '–')}/{s.get('waypoints_total', '–')}",
                _fmt(s.get("steps")),
                _fmt(s.get("rolls")),
                _fmt(s.get("recoveries")),
                _fmt(s.get("com_path_rms_error_m", s.get("rms_path_error"))),
                _fmt(s.get("com_path_max_error_m", s.get("max_path_error"))),
                _fmt(s.get("max_constraint_violation")),
                _fmt(s.get("step_time_median_ms")),
                _fmt(s.get("wall_time_s")),
                _fmt(s.get("min_sigma")) if s.get("min_sigma") is not None else "off",
                _fmt((r.get("soundness") or {}).get("sigma_h_min")),
                _fmt((r.get("soundness") or {}).get("sigma_r_min")),
                _fmt((r.get("soundness") or {}).get("peak_force_N")),
                _fmt((r.get("soundness") or {}).get("friction_demand")),
                paper.get(("locomotion", r["variant"]), "–") if r["method"] == "paper" else "(beyond the paper)",
            ]
        )
    blocks: list = [
        (
            "p",
            "Centre-of-mass velocity control along the paper's S (§IV) with each cost. 'paper' is Algorithm 1 as "
            "published; 'recovery' adds larkit's recovery when a step has no feasible motion. The worst constraint "
            "value is the largest violation over every frame found by the independent checker (`larkit check`, "
            "tolerance 1e-6 m: values of 1e-13 are round-off, ≤ 0 means none). 'paper' and 'recovery' run with "
            "the sound guard off (--min-sigma 0); 'sound' is recovery with the guard at its measured floor (issue 21). "
            "sigma(H) and sigma(R) are the lowest over the frames (larkit.soundness, own SVD per frame); the peak "
            "force (N, pinned contacts) and the friction demand max |f_t|/f_n are from larkit.statics when present.",
        ),
        (
            "table",
            [
                "cost",
                "method",
                "completed",
                "waypoints",
                "steps",
                "rolls",
                "recoveries",
                "RMS path error (m)",
                "max path error (m)",
                "worst violation",
                "median step (ms)",
                "wall (s)",
                "sigma guard",
                "lowest sigma(H)",
                "lowest sigma(R)",
                "peak force (N)",
                "friction demand",
                "paper",
            ],
            table,
        ),
    ]
    combined = _combined_com_figure(out, results) if loco else None
    if combined:
        blocks.append(("figure", combined, "Fig. 4: centre-of-mass paths of every run against the S waypoints"))
    for r in loco:
        for fig in _figures(Path(r.get("out", "")), out):
            blocks.append(("figure", fig, f"{r['variant']} ({r['method']}): {Path(fig).stem.replace('_', ' ')}"))
        if r.get("error"):
            blocks.append(("p", f"{r['key']}: {r['error']}"))
    sections.append(("Locomotion", blocks))
    sections.append((BOTH_PICTURES, _both_tables(results)))
    forced = [r for r in exps if str(r.get("method", "")).startswith("force")]
    if forced:
        sections.append(("Forces", _forces_blocks(forced, out)))
    morph = [r for r in exps if r["kind"] == "morph"]
    table = []
    for r in morph:
        s = r.get("summary") or {}
        table.append(
            [
                r["variant"],
                r["method"],
                _fmt(s.get("chamfer_distance")),
                _fmt(s.get("hausdorff_distance")),
                _fmt(s.get("iterations")),
                _fmt(s.get("converged")),
                _fmt(s.get("max_constraint_violation")),
                _fmt(s.get("wall_time_s")),
                paper.get(("morph", r["variant"]), "–") if r["method"] == "paper" else "(beyond the paper)",
            ]
        )
    blocks = [
        (
            "p",
            "Shape morphing (§V): the energy of eq. 18-22 descended through Algorithm 1 with the tracking cost "
            "(eq. 23). 'paper' places the target as the paper does; 'aligned' first aligns it to the robot "
            "(larkit's answer to the local minima the paper reports). Distances are between the target points and "
            "the robot's outer surface, in metres.",
        ),
        (
            "table",
            [
                "target",
                "placement",
                "Chamfer (m)",
                "Hausdorff (m)",
                "iterations",
                "converged",
                "worst violation",
                "wall (s)",
                "paper",
            ],
            table,
        ),
    ]
    for r in morph:
        for fig in _figures(Path(r.get("out", "")), out):
            blocks.append(("figure", fig, f"{r['variant']} ({r['method']}): {Path(fig).stem.replace('_', ' ')}"))
        if r.get("error"):
            blocks.append(("p", f"{r['key']}: {r['error']}"))
    sections.append(("Shape morphing", blocks))
    links = []
    for r in exps:
        for suffix, p in (r.get("renders") or {}).items():
            kind = "interactive 3D viewer" if suffix == ".html" else "animation"
            links.append((str(Path(p).relative_to(out)), f"{r['key']}: {kind}"))
    speed = results.get("speed")
    waiting = [("p", "MuJoCo replays run after the experiments.")]
    sections.append(("How fast can this plan be run?", _speed_blocks(speed) if speed else waiting))
    planning = [r for r in exps if r["kind"] == "plan"]
    if planning:  # issue 17: one planning run, its figure; the benchmark table is in docs/planning.md
        pblocks: list = [
            (
                "p",
                "Planning to a goal around obstacles (docs/planning.md): weighted A* over the roll graph, every "
                "edge carried out by certified Algorithm 1 steps and a roll. The success table over 33 seeded "
                "scenes is in docs/planning.md (benchmarks/bench_planning.py).",
            )
        ]
        bench = benchmark_tables()
        if bench:  # the benchmark's own table, as bench_planning.py wrote it into docs/planning.md
            pblocks.append(("p", "The planning benchmark (benchmarks/bench_planning.py, totals per robot and search):"))
            pblocks += [("table", header, rows) for header, rows in bench]
        for r in planning:
            s = r.get("summary") or {}
            keys = ("reached", "distance_to_goal_m", "rolls", "steps", "nodes_expanded", "plan_time_s")
            pblocks.append(
                (
                    "table",
                    ["run", *keys, "max_constraint_violation"],
                    [[r["key"], *(_fmt(s.get(k)) for k in keys), _fmt(s.get("max_constraint_violation"))]],
                )
            )
            plan_png = Path(r["out"]) / "plan.png"
            if plan_png.exists():
                pblocks.append(("figure", str(plan_png.relative_to(out)), f"{r['key']}: footprints and CoM path"))
            viewer = (r.get("renders") or {}).get(".html")
            if viewer:  # the viewer draws the scene's terrain and obstacles (docs/planning.md)
                rel = str(Path(viewer).relative_to(out))
                pblocks.append(("links", [(rel, f"{r['key']}: interactive 3D viewer of the plan in its scene")]))
        sections.append(("Planning", pblocks))
    sections.append(("Animations and viewers", [("links", links)] if links else [("p", "No renders were made.")]))
    wall = results.get("wall_time_s")
    sections.append(
        (
            "Reproducibility",
            [
                (
                    "p",
                    "Every run is deterministic: the same command gives a bit-identical trajectory. Each folder "
                    "holds trajectory.npz (re-render with `larkit render`, re-check with `larkit check`, export "
                    "hardware commands with `larkit export`), summary.json and run.log.",
                ),
                (
                    "p",
                    (
                        "Status: complete"
                        if complete
                        else "Status: running (this report is rewritten as each experiment finishes)"
                    )
                    + (f"; demo wall time {wall:.0f} s." if wall else ".")
                    + (" Reduced run (--quick)." if results.get("quick") else ""),
                ),
            ],
        )
    )
    return sections


#: The planning benchmark's table, written between these markers by benchmarks/bench_planning.py --docs.
PLANNING_DOC = Path(__file__).resolve().parents[2] / "docs" / "planning.md"
_BENCH_BEGIN, _BENCH_END = "<!-- bench_planning:begin -->", "<!-- bench_planning:end -->"


def benchmark_tables(doc: Path = PLANNING_DOC) -> list[tuple[list[str], list[list[str]]]]:
    """The markdown tables between the benchmark's markers of ``doc``, as ``(header, rows)``;
    of the first (per scene kind) only its totals (kind ``all``). Empty when the file or the
    markers are missing (an installed package without the repository's docs)."""
    try:
        text = doc.read_text(encoding="utf-8")
        body = text[text.index(_BENCH_BEGIN) + len(_BENCH_BEGIN) : text.index(_BENCH_END)]
    except (OSError, ValueError):
        return []
    tables: list[tuple[list[str], list[list[str]]]] = []
    for chunk in body.strip().split("\n\n"):
        lines = [ln.strip() for ln in chunk.strip().splitlines() if ln.strip().startswith("|")]
        if len(lines) < 3:
            continue
        cells = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines]
        header, rows = cells[0], cells[2:]
        if not tables and "kind" in header:
            rows = [r for r in rows if r[header.index("kind")] == "all"]
        tables.append((header, rows))
    return tables


def _both_tables(results: dict[str, Any]) -> list:
    """The README's two locomotion tables (issue 21), from the same rows (``larkit.results_table``)."""
    from .results_table import LOCO_HEADER, PAPER_METHODS, SOUND_METHODS, loco_table

    try:
        paper_rows, sound_rows = loco_table(results, PAPER_METHODS), loco_table(results, SOUND_METHODS)
    except (KeyError, TypeError, ValueError):  # a run still going or broken: its table waits
        return [("p", "The tables follow when every S run has its summary.")]
    return [
        (
            "p",
            "Each S run's soundness (larkit.soundness: the lowest sigma(H) and sigma(R) over the poses the robot "
            "stands in, own SVD per frame; the peak actuator force and the friction demand from larkit.statics, "
            "pinned contacts) and its physics verdict (MuJoCo replay at speed factor 1). First the paper-faithful "
            "runs, with the sound guard off (--min-sigma 0), then the runs under the sound defaults "
            f"(sigma >= {TOL.sound_sigma:g}, docs/soundness.md).",
        ),
        ("table", LOCO_HEADER, paper_rows),
        ("table", LOCO_HEADER, sound_rows or [["(no run under the sound defaults)", *["–"] * 9]]),
    ]


def _speed_blocks(speed: dict[str, Any]) -> list:
    """The MuJoCo replays of the S at several speed factors (``larkit.sim.speed``)."""
    if speed.get("error"):
        return [("p", f"MuJoCo replay not run: {speed['error']}")]
    from .sim.speed import TABLE_HEADER, table_rows

    lim = speed["limit"]
    text = (
        "The plan's lengths L(t) replayed in MuJoCo (larkit simulate: point-mass joints, tendon actuators of "
        "1e6 N/m, friction 0.5), the plan run F times faster. 'follows': the CoM stays within the tolerance of "
        "the plan and the robot lands on the planned faces in the planned order. "
        f"Fastest following factor: {_fmt(lim['fastest_following'])}; first diverging: "
        f"{_fmt(lim['first_diverging'])}. benchmarks/bench_sim.py runs F = 0.5 to 32 on pyramid34 and the "
        "octahedron (docs/dynamics.md)."
    )
    return [
        ("p", text),
        ("table", TABLE_HEADER, table_rows(speed["rows"])),
        ("figure", speed["figure"], "CoM error and quasi-static index against the speed factor"),
    ]


def _forces_blocks(runs: list[dict[str, Any]], out: Path) -> list:
    """The "Forces" section: the statics of the formation S with and without the force limits."""
    table = []
    for r in runs:
        s = r.get("summary") or {}
        f = s.get("forces") or {}
        table.append(
            [
                r["method"],
                _fmt(s.get("completed")),
                _fmt(s.get("steps")),
                _fmt(s.get("com_path_rms_error_m")),
                _fmt(f.get("max_compression_N")),
                _fmt(f.get("max_tension_N")),
                _fmt(s.get("max_friction_utilisation")),
                _fmt(f.get("max_friction_utilisation") and f["max_friction_utilisation"] * f.get("mu", 0.5)),
                _fmt(s.get("min_normal_force_N")),
                _fmt(s.get("forces_ok")),
            ]
        )
    blocks: list = [
        (
            "p",
            "The formation S on pyramid34-forces (1 kg joints, 1.5 kg actuators, ±500 N limits, μ = 0.5; the "
            "parameters and their grounds are in docs/statics.md): linear-elastic statics of every frame with the "
            "contacts pinned. 'forces' measures the paper's run; 'force-limits' keeps every frame within the "
            "limits, the friction cone and f_n ≥ 0 (`--force-limits`).",
        ),
        (
            "table",
            [
                "run",
                "completed",
                "steps",
                "RMS path error (m)",
                "peak compression (N)",
                "peak tension (N)",
                "friction utilisation",
                "friction needed",
                "min normal force (N)",
                "within limits",
            ],
            table,
        ),
    ]
    for r in runs:
        fig = Path(r.get("out", "")) / "forces.png"
        if fig.exists():
            blocks.append(("figure", str(fig.relative_to(out)), f"{r['method']}: force history and friction"))
    return blocks


def _markdown(sections: list[tuple[str, list]]) -> str:
    lines = ["# larkit demo: the paper's experiments on pyramid34", ""]
    for title, blocks in sections:
        lines += [f"## {title}", ""]
        for b in blocks:
            if b[0] == "p":
                lines += [b[1], ""]
            elif b[0] == "table":
                lines.append("| " + " | ".join(b[1]) + " |")
                lines.append("|" + "---|" * len(b[1]))
                lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in b[2]]
                lines.append("")
            elif b[0] == "figure":
                lines += [f"![{b[2]}]({b[1]})", ""]
            elif b[0] == "links":
                lines += [f"- [{label}]({href})" for href, label in b[1]] + [""]
    return "\n".join(lines)


def _html(sections: list[tuple[str, list]]) -> str:
    esc = html.escape
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>larkit demo report</title><style>",
        "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}",
        "table{border-collapse:collapse;margin:1em 0;font-size:.9em}td,th{border:1px solid #ccc;padding:.3em .6em}",
        "th{background:#f3f3f3}figure{display:inline-block;vertical-align:top;width:48%;margin:1em 1% 1em 0}",
        "img{max-width:100%}figcaption{color:#555;font-size:.9em}",
        "</style></head><body><h1>larkit demo: the paper's experiments on pyramid34</h1>",
    ]
    for title, blocks in sections:
        parts.append(f"<h2>{esc(title)}</h2>")
        for b in blocks:
            if b[0] == "p":
                parts.append(f"<p>{esc(b[1])}</p>")
            elif b[0] == "table":
                parts.append("<table><tr>" + "".join(f"<th>{esc(h)}</th>" for h in b[1]) + "</tr>")
                parts += ["<tr>" + "".join(f"<td>{esc(str(c))}</td>" for c in row) + "</tr>" for row in b[2]]
                parts.append("</table>")
            elif b[0] == "figure":
                parts.append(
                    f"<figure><img src='{esc(b[1])}' alt='{esc(b[2])}'><figcaption>{esc(b[2])}</figcaption></figure>"
                )
            elif b[0] == "links":
                parts.append("<ul>" + "".join(f"<li><a href='{esc(h)}'>{esc(t)}</a></li>" for h, t in b[1]) + "</ul>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_report(
    out: Path, results: dict[str, Any], paper: dict[tuple[str, str], str], complete: bool
) -> tuple[Path, Path]:
    """Write ``report.html``, ``report.md`` and ``results.json`` into ``out`` (atomically)."""
    sections = _sections(out, results, paper, complete)
    written = []
    for name, text in (
        ("report.html", _html(sections)),
        ("report.md", _markdown(sections)),
        ("results.json", json.dumps(results, indent=1, default=str)),
    ):
        write_text_atomic(out / name, text)
        written.append(out / name)
    return written[0], written[1]
