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

__all__ = ["REPORT_SECTIONS", "write_report"]

REPORT_SECTIONS = ("Robot", "Locomotion", "Shape morphing", "Animations and viewers", "Reproducibility")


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
                paper.get(("locomotion", r["variant"]), "–") if r["method"] == "paper" else "(beyond the paper)",
            ]
        )
    blocks: list = [
        (
            "p",
            "Centre-of-mass velocity control along the paper's S (§IV) with each cost. 'paper' is Algorithm 1 as "
            "published; 'recovery' adds larkit's recovery when a step has no feasible motion. The worst constraint "
            "value is the largest violation over every frame found by the independent checker (`larkit check`, "
            "tolerance 1e-6 m: values of 1e-13 are round-off, ≤ 0 means none).",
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
