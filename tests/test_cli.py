"""The command line: outputs, and one-line errors that leave nothing behind."""

from __future__ import annotations

import csv
import json

import pytest
from conftest import save, two_rooms
from typer.testing import CliRunner

from explorenav.cli import app
from explorenav.errors import ExploreNavError

runner = CliRunner()


def run(*args):
    """Invoke the CLI; ExploreNavError surfaces as the exception, as main() would print it."""
    return runner.invoke(app, [str(a) for a in args])


def test_help_lists_subcommands():
    r = run("--help")
    assert r.exit_code == 0
    for cmd in ("houses", "rollout", "bench"):
        assert cmd in r.output


def test_rollout_writes_outputs(two_rooms_path, tmp_path):
    out = tmp_path / "ro"
    r = run("rollout", "--house", two_rooms_path, "--steps", 30, "--out", out, "--seed", 1)
    assert r.exit_code == 0, r.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 30 and summary["true_coverage_m2"] > 0
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert len(lines) == 32 and lines[0].startswith("step,action,x_m")
    rows = [line.split(",") for line in lines[1:]]
    assert sum(summary["actions"].values()) == 30 and all(summary["actions"][name] == sum(r[1] == name for r in rows[1:]) for name in summary["actions"])
    hops = [((float(b[2]) - float(a[2])) ** 2 + (float(b[3]) - float(a[3])) ** 2) ** 0.5 for a, b in zip(rows, rows[1:])]
    assert summary["path_length_m"] == pytest.approx(sum(hops), abs=1e-3) and summary["path_length_m"] > 0
    assert (out / "map.png").stat().st_size > 100


def test_rollout_video_shows_every_step(two_rooms_path, tmp_path):
    import cv2

    video = tmp_path / "clips" / "ep.mp4"
    r = runner.invoke(app, ["rollout", "--house", str(two_rooms_path), "--agent", "frontier", "--steps", "8", "--out", str(tmp_path / "r"), "--video", str(video)])
    assert r.exit_code == 0, r.output
    clip = cv2.VideoCapture(str(video))
    assert int(clip.get(cv2.CAP_PROP_FRAME_COUNT)) == 9  # the start and every step
    ok, frame = clip.read()
    assert ok and frame.shape[0] == 360 and frame.shape[1] > 360  # the view beside the map
    import imageio_ffmpeg

    meta = next(imageio_ffmpeg.read_frames(str(video)))
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p")  # what browsers play
    assert [p.name for p in video.parent.iterdir()] == ["ep.mp4"]  # no temporary file left
    r = runner.invoke(app, ["rollout", "--house", str(two_rooms_path), "--out", str(tmp_path / "r2"), "--video", str(tmp_path / "ep.avi")])
    assert isinstance(r.exception, ExploreNavError) and "write an .mp4 file" in str(r.exception)
    assert not (tmp_path / "r2").exists()


def test_video_caption_stays_inside_its_panel():
    import numpy as np

    from explorenav.tasks.video import CAPTION_MARGIN_PX, _caption

    panel = np.zeros((360, 200, 3), np.uint8)
    _caption(panel, "a_very_long_outside_agent_label_that_would_run_into_the_map_panel " * 3)
    drawn = np.flatnonzero(panel.any(axis=(0, 2)))
    assert drawn.size and drawn.max() < 200 - CAPTION_MARGIN_PX + 4  # cut short within the panel, its box included


def test_rollout_runs_house_aware_oracle(two_rooms_path, tmp_path):
    out = tmp_path / "oracle"
    r = run("rollout", "--house", two_rooms_path, "--agent", "oracle", "--steps", 40, "--out", out)
    assert r.exit_code == 0, r.output
    assert json.loads((out / "summary.json").read_text())["agent"] == "oracle"
    with open(out / "trajectory.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 41  # the start and 40 steps
    assert {(r["x_m"], r["y_m"]) for r in rows} != {(rows[0]["x_m"], rows[0]["y_m"])}  # it moved
    assert float(rows[-1]["true_coverage_m2"]) > float(rows[0]["true_coverage_m2"])  # and saw more of the house


def test_malformed_house_is_one_line_error_and_writes_nothing(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "explorenav.house", "version": 1, "id": ')
    out = tmp_path / "ro"
    r = run("rollout", "--house", bad, "--out", out)
    assert isinstance(r.exception, ExploreNavError)
    msg = str(r.exception)
    assert "bad.json" in msg and "malformed JSON" in msg and "\n" not in msg
    assert not out.exists()


def test_invalid_and_future_house_files(tmp_path):
    data = two_rooms().to_json_dict()
    data["rooms"][0]["polygon"] = [[0, 0]]
    bad = tmp_path / "short.json"
    bad.write_text(json.dumps(data))
    r = run("houses", "show", bad, "--out", tmp_path / "x.png")
    assert "rooms.0.polygon" in str(r.exception)
    assert not (tmp_path / "x.png").exists()
    data = two_rooms().to_json_dict()
    data["version"] = 99
    future = tmp_path / "future.json"
    future.write_text(json.dumps(data))
    r = run("houses", "show", future, "--out", tmp_path / "x.png")
    assert "unsupported house schema version 99" in str(r.exception)


def test_houses_show_and_stats(tmp_path):
    path = save(two_rooms(), tmp_path)
    r = run("houses", "show", path, "--out", tmp_path / "layout.png")
    assert r.exit_code == 0
    import cv2

    from explorenav.houses.topdown import LAYOUT_COLOURS

    img = cv2.imread(str(tmp_path / "layout.png"))[..., ::-1]
    colours = {tuple(c) for c in img.reshape(-1, 3).tolist()}
    assert set(LAYOUT_COLOURS.values()) <= colours  # traversable, occupied and the outside, each its own colour
    r = run("houses", "stats", tmp_path, "--json")
    stats = json.loads(r.output)
    assert stats["count"] == 1 and stats["rooms_mean"] == 2
    assert 20.0 < stats["area_mean_m2"] < 24.0  # 8 m x 3 m less the walls


def test_main_prints_one_line(monkeypatch, capsys, tmp_path):
    import sys

    import pytest

    from explorenav import cli

    monkeypatch.setattr(sys, "argv", ["explorenav", "rollout", "--house", str(tmp_path / "missing.json")])
    with pytest.raises(SystemExit) as e:
        cli.main()
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "missing.json: house file not found" in err and "\n" not in err


def test_train_imagenet_weights_on_a_recipe_without_resnet_is_one_line(two_rooms_path, tmp_path):
    from pathlib import Path

    recipe = Path(__file__).resolve().parent.parent / "recipes/cpu/rl_map_rgb.yaml"
    weights = tmp_path / "w.pth"
    weights.write_bytes(b"")
    out = tmp_path / "run"
    r = run("train", "--recipe", recipe, "--set", f"env.houses=[{two_rooms_path}]", "--out", out, "--imagenet-weights", weights)
    assert isinstance(r.exception, ExploreNavError)
    assert "--imagenet-weights" in str(r.exception) and "\n" not in str(r.exception) and not out.exists()
