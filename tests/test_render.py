"""``larkit render``: PNG snapshot grid, GIF/MP4 animation, self-contained HTML viewer."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from larkit.cli import main
from larkit.errors import InputError
from larkit.outputs import render
from larkit.outputs._synthetic import synthetic_trajectory
from larkit.outputs.html import read_viewer_data
from larkit.trajectory import Trajectory, load_trajectory, save_trajectory

FIELDS = {f.name for f in dataclasses.fields(Trajectory)}


def as_trajectory(d: dict) -> Trajectory:
    extra = {k: np.asarray(v) for k, v in d.items() if k not in FIELDS}
    return Trajectory(**{k: v for k, v in d.items() if k in FIELDS}, extra=extra)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A locomotion and a morph trajectory, written and read back through larkit.trajectory."""
    root = tmp_path_factory.mktemp("traj")
    out = {}
    for task in ("locomotion", "morph"):
        d = synthetic_trajectory(task, n_frames=30)
        d.pop("masses")
        save_trajectory(as_trajectory(d), root / f"{task}.npz")
        out[task] = root / f"{task}.npz"
    return out


@pytest.mark.parametrize("task", ["locomotion", "morph"])
def test_gif_frame_count_size_and_timing(tmp_path, files, task):
    traj = load_trajectory(files[task])
    out = render(traj, tmp_path / "a.gif", max_frames=5, fps=10)
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == 5
        assert im.size == (800, 600)
        assert im.info["duration"] == 100  # ms at 10 fps
        first = np.asarray(im.convert("RGB"))
        im.seek(4)
        last = np.asarray(im.convert("RGB"))
    assert first.std() > 10 and np.abs(first.astype(int) - last).sum() > 0


def test_gif_of_fewer_frames_than_max(tmp_path):
    tr = synthetic_trajectory(n_frames=3)
    with Image.open(render(tr, tmp_path / "b.gif")) as im:
        assert im.n_frames == 3


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed (apt-get install ffmpeg)")
def test_mp4_through_ffmpeg(tmp_path, files):
    out = render(load_trajectory(files["locomotion"]), tmp_path / "a.mp4", max_frames=9, fps=12, color="rate")
    head = out.read_bytes()[:12]
    assert head[4:8] == b"ftyp"
    if shutil.which("ffprobe"):
        probe = subprocess.run(
            ["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-of", "csv=p=0",
             "-show_entries", "stream=codec_name,width,height,nb_read_frames,r_frame_rate", str(out)],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        assert probe.stdout.strip() == "h264,800,600,12/1,9"


def test_mp4_without_ffmpeg_is_a_clear_error(tmp_path, files, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))  # an empty directory: no ffmpeg anywhere
    with pytest.raises(InputError, match=r"needs ffmpeg.*install it"):
        render(synthetic_trajectory(), tmp_path / "a.mp4")
    assert main(["render", str(files["morph"]), "--to", str(tmp_path / "b.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ffmpeg" in err and "Traceback" not in err
    assert not (tmp_path / "a.mp4").exists() and not (tmp_path / "b.mp4").exists()


def test_png_grid(tmp_path, files):
    traj = load_trajectory(files["morph"])
    with (
        Image.open(render(traj, tmp_path / "six.png")) as six,
        Image.open(render(traj, tmp_path / "two.png", max_frames=2)) as two,
    ):
        assert six.format == two.format == "PNG"
        assert six.size[0] > two.size[0] and six.size[1] > two.size[1]


@pytest.mark.parametrize("task", ["locomotion", "morph"])
def test_html_embeds_the_trajectory(tmp_path, files, task):
    traj = load_trajectory(files[task])
    page = render(traj, tmp_path / "v.html", color="rate", fps=15)
    d = read_viewer_data(page)
    T, n = traj.positions.shape[:2]
    assert (d["n_frames"], d["n_vertices"], d["n_edges"], d["source_frames"]) == (T, n, traj.n_edges, T)
    assert d["frames"] == list(range(T))
    assert d["edges"] == traj.edges.tolist()
    np.testing.assert_allclose(np.array(d["positions"]).reshape(T, n, 3), traj.positions, atol=5e-7)
    np.testing.assert_allclose(d["time"], traj.time, atol=5e-7)
    np.testing.assert_allclose(d["lengths"], traj.lengths, atol=5e-7)
    np.testing.assert_allclose(d["length_rates"], traj.length_rates, atol=5e-7)
    np.testing.assert_allclose(d["com"], traj.com, atol=5e-7)
    assert d["limits"] == {
        "min_length": traj.min_length,
        "max_length": traj.max_length,
        "diameter": traj.diameter,
        "rate_limit": traj.rate_limit,
    }
    assert d["color"]["default"] == "rate" and d["fps"] == 15
    assert d["color"]["length"]["min"] == traj.min_length and d["color"]["rate"]["max"] == traj.rate_limit
    if task == "morph":
        np.testing.assert_allclose(d["target_points"], traj.target_points, atol=5e-7)
        assert d["faces"] == traj.faces.tolist() and d["waypoints"] is None
    else:
        np.testing.assert_allclose(d["waypoints"], traj.waypoints, atol=5e-7)
        assert d["target_points"] is None
        assert d["follow"] is True  # the walk is longer than the robot: the camera follows


def test_html_subsamples_frames(tmp_path, files):
    traj = load_trajectory(files["locomotion"])
    d = read_viewer_data(render(traj, tmp_path / "v.html", max_frames=5))
    assert d["frames"] == [0, 7, 14, 22, 29] and d["n_frames"] == 5
    np.testing.assert_allclose(np.array(d["positions"]).reshape(5, -1, 3), traj.positions[d["frames"]], atol=5e-7)


def test_html_is_self_contained(tmp_path, files):
    text = render(load_trajectory(files["morph"]), tmp_path / "v.html").read_text()
    assert not re.search(r"\b(src|href)\s*=", text)  # nothing loaded from elsewhere
    for needle in ("fetch(", "XMLHttpRequest", "import(", "http://", "https://", "WebSocket"):
        assert needle not in text
    assert "default-src 'none'" in text  # and the page's CSP forbids it anyway


def test_html_escapes_hostile_names(tmp_path):
    tr = synthetic_trajectory()
    tr["robot_name"] = "</script><script>alert(1)</script>__LARKIT_JS__"
    page = render(tr, tmp_path / "v.html")
    text = page.read_text()
    assert text.count("<script") == 2 and text.count("</script>") == 2
    assert read_viewer_data(page)["robot_name"] == tr["robot_name"]


def test_recorded_min_clearance_survives_the_file(tmp_path):
    d = synthetic_trajectory(n_frames=5)
    d["min_clearance"] = np.full(5, 0.123)
    d.pop("masses")
    save_trajectory(as_trajectory(d), tmp_path / "t.npz")
    from larkit.outputs.view import min_clearance_history, view

    np.testing.assert_array_equal(min_clearance_history(view(load_trajectory(tmp_path / "t.npz"))), 0.123)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"out": "a.jpg"}, "unknown render suffix '.jpg'"),
        ({"out": "a.html", "color": "speed"}, "--color"),
        ({"out": "a.gif", "max_frames": 0}, "--max-frames"),
        ({"out": "a.gif", "fps": -1.0}, "--fps"),
        ({"out": "a.html", "fps": 1e9}, "--fps"),
    ],
)
def test_render_input_errors(tmp_path, kwargs, needle):
    out = tmp_path / kwargs.pop("out")
    with pytest.raises(InputError, match=re.escape(needle)):
        render(synthetic_trajectory(n_frames=3), out, **kwargs)
    assert not out.exists()


@pytest.mark.parametrize("suffix", [".png", ".gif", ".html"])
def test_cli_render(tmp_path, files, capsys, suffix):
    out = tmp_path / f"r{suffix}"
    assert main(["render", str(files["locomotion"]), "--to", str(out), "--max-frames", "3", "--color", "rate"]) == 0
    assert out.exists() and f"wrote {out}" in capsys.readouterr().out


def test_cli_render_errors(tmp_path, files, capsys):
    assert main(["render", str(tmp_path / "missing.npz"), "--to", str(tmp_path / "a.png")]) == 2
    assert "missing.npz" in capsys.readouterr().err
    assert main(["render", str(files["morph"]), "--to", str(tmp_path / "a.bmp")]) == 2
    assert "unknown render suffix" in capsys.readouterr().err
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    assert main(["render", str(tmp_path / "bad.npz"), "--to", str(tmp_path / "a.png")]) == 2
    with pytest.raises(SystemExit) as exc:
        main(["render", str(files["morph"]), "--to", str(tmp_path / "a.gif"), "--max-frames", "0"])
    assert exc.value.code == 2


def test_terrain_is_drawn_and_embedded(tmp_path):
    from larkit.terrain import Step, terrain_from_spec

    d = synthetic_trajectory(n_frames=6)
    spec = Step(height_m=0.2, position=1.0, ramp=0.05).to_spec()
    d["terrain"] = json.dumps(spec)
    d["positions"][:, :, 2] += 0.2 * (d["positions"][:, :, 0] > 0.9)  # lift what is past the step
    with Image.open(render(d, tmp_path / "s.png", max_frames=2)) as im:
        assert im.size[0] > 200
    g = read_viewer_data(render(d, tmp_path / "s.html"))["terrain"]
    X, Y = np.meshgrid(np.linspace(g["x0"], g["x1"], g["n"]), np.linspace(g["y0"], g["y1"], g["n"]))
    want = terrain_from_spec(spec).height(np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
    np.testing.assert_allclose(g["heights"], want, atol=5e-7)
    assert g["x0"] < d["positions"][..., 0].min() and g["x1"] > d["positions"][..., 0].max()
    d["terrain"] = json.dumps({"type": "flat"})
    assert read_viewer_data(render(d, tmp_path / "f.html"))["terrain"] is None
    d["terrain"] = json.dumps({"type": "volcano"})
    with pytest.raises(InputError, match=r"trajectory: key 'terrain': .*volcano"):
        render(d, tmp_path / "v.html")


def test_html_frame_budget_for_large_robots(tmp_path, monkeypatch):
    import larkit.outputs as R

    tr = synthetic_trajectory(n_frames=40)
    per_frame = 3 * 6 + 2 * 12 + 3
    monkeypatch.setattr(R, "HTML_NUMBER_BUDGET", 10 * per_frame)
    assert read_viewer_data(render(tr, tmp_path / "a.html"))["n_frames"] == 10
    assert read_viewer_data(render(tr, tmp_path / "b.html", max_frames=25))["n_frames"] == 25  # explicit wins
