"""Demonstrations: schema, import, oracle generation, recorder, replay and the BC dataset (fast, tiny houses)."""

from __future__ import annotations

import io
import json
import re
import math

import numpy as np
import pytest
from conftest import box_room, save, two_rooms
from rich.console import Console

from explorenav.demos.dataset import DemoDataset
from explorenav.demos.generate import generate_demos
from explorenav.demos.demonstrator import CollisionBody, plan_house
from explorenav.demos.importer import import_demos
from explorenav.demos.record import Recorder
from explorenav.demos.replay import replay_demos
from explorenav.demos.schema import make_demo, read_demos, write_demos
from explorenav.demos.tools import demo_stats, draw_demo
from explorenav.errors import ExploreNavError
from explorenav.houses.geometry import collision_boxes
from explorenav.houses.schema import load_house
from explorenav.sim.actions import ACTION_NAMES, Action
from explorenav.sim.collision import Collider
from explorenav.sim.pose import Pose2
from explorenav.io import file_sha256

TO_EQA = {"forward": "fwd", "backward": "bwd", "turn_left": "left", "turn_right": "right", "strafe_left": "sleft", "strafe_right": "sright"}


def walk(house, start: tuple, actions: list[str]) -> list[Pose2]:
    """True poses of a scripted walk, from the simulator's own motion model."""
    body = CollisionBody(Collider(collision_boxes(house, "open"), 0.15), Pose2(*start))
    poses = [body.pose]
    for a in actions:
        body.step(Action[a.upper()])
        poses.append(body.pose)
    return poses


# Two rooms: a full spin at (1, 1.5), through the door at x = 4 into the bedroom,
# strafes, a backward step, and forward into the east wall (bumps).
SCRIPT = ["turn_left"] * 40 + ["forward"] * 20 + ["turn_right"] * 10 + ["strafe_left", "strafe_right"] * 3 + ["backward"] * 2 + ["turn_left"] * 10 + ["forward"] * 12
START = (1.0, 1.5, 0.0)


def eqa_record(house_id: str, poses: list[Pose2], actions: list[str], **extra) -> dict:
    return {"house_id": house_id, "loc": [[p.x_m, 1.0, p.y_m, math.degrees(p.yaw_rad)] for p in poses], "actions": [TO_EQA[a] for a in actions], **extra}


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A house folder (two_rooms, box), an EQA import file, and a replayed dataset of imported + oracle + tampered demos."""
    root = tmp_path_factory.mktemp("demos")
    houses = root / "houses"
    house = two_rooms()
    save(house, houses)
    save(box_room(), houses)
    poses = walk(house, START, SCRIPT)
    assert len(SCRIPT) >= 100 and poses[-1] == poses[-2]  # the last forward bumps into the wall
    short = walk(house, START, SCRIPT[:50])
    records = [
        eqa_record("two_rooms", poses, SCRIPT, question="what colour is the bed?"),
        eqa_record("two_rooms", short, SCRIPT[:50]),
        eqa_record("no_such_house", poses, SCRIPT),
        {**eqa_record("two_rooms", poses, SCRIPT), "actions": [TO_EQA[a] for a in SCRIPT[:-1]] + ["jump"]},
    ]
    eqa_file = root / "eqa.json"
    eqa_file.write_text(json.dumps(records))
    jsonl = root / "eqa.jsonl"
    jsonl.write_text(json.dumps(records[0]) + "\n{not json\n" + json.dumps({"house_id": "two_rooms", "loc": [], "actions": []}) + "\n")
    imported_file = root / "imported.jsonl"
    demos, report = import_demos([eqa_file, jsonl], houses, out=imported_file)

    oracle = generate_demos(houses, count=2, seed=3, workers=1, max_steps=150)  # short: replay time
    bad = oracle[0].to_json_dict()
    bad["poses"][50] = [bad["poses"][50][0] + 0.2, bad["poses"][50][1], bad["poses"][50][2]]
    all_file = root / "all.jsonl"
    write_demos(all_file, read_demos(imported_file)[:1] + oracle + [make_demo(bad["house_id"], bad["house_sha256"], bad["poses"], bad["actions"], "oracle")])
    dataset = root / "dataset"
    replay = replay_demos(all_file, houses, dataset, workers=1, val_fraction=0.0)
    return {"root": root, "houses": houses, "house": house, "poses": poses, "import_report": report, "imported": demos,
            "oracle": oracle, "all_file": all_file, "dataset": dataset, "replay": replay}


# -- schema -----------------------------------------------------------------------------------------
def test_corrupt_lines_are_reported_with_their_line_number(world, tmp_path):
    good = read_demos(world["all_file"])[0].to_line()
    path = tmp_path / "demos.jsonl"
    path.write_text(good + "\n" + good + "\n\n" + good[:-5] + "\n")
    with pytest.raises(ExploreNavError, match=r"demos\.jsonl line 4: malformed JSON"):
        read_demos(path)
    broken = json.loads(good)
    broken["poses"] = broken["poses"][:-1]
    path.write_text(good + "\n" + json.dumps(broken) + "\n")
    with pytest.raises(ExploreNavError, match=r"demos\.jsonl line 2: invalid demo: .*poses for"):
        read_demos(path)
    broken = json.loads(good)
    broken["actions"][3] = "fly"
    path.write_text(json.dumps(broken) + "\n")
    with pytest.raises(ExploreNavError, match=r"line 1: invalid demo: actions: .*actions\[3\] is unknown action 'fly'"):
        read_demos(path)
    path.write_text(json.dumps({**json.loads(good), "version": 2}) + "\n")
    with pytest.raises(ExploreNavError, match="line 1: unsupported demo schema version 2"):
        read_demos(path)


# -- import -----------------------------------------------------------------------------------------
def test_import_keeps_good_records_and_reports_each_bad_one(world):
    report = world["import_report"]
    assert report["records"] == 7 and report["kept"] == 2 and report["written"]
    assert report["dropped_by_reason"] == {"malformed": 2, "too short": 1, "unknown action": 1, "unknown house": 1}
    messages = {p["where"].split("/")[-1]: p["message"] for p in report["problems"]}
    assert "only 50 steps" in messages["eqa.json record 2"]
    assert "unknown house 'no_such_house'" in messages["eqa.json record 3"]
    assert "unknown action 'jump' at actions[99]" in messages["eqa.json record 4"]
    assert "malformed JSON" in messages["eqa.jsonl line 2"]
    assert "malformed EmbodiedQA record" in messages["eqa.jsonl line 3"]
    demo = world["imported"][0]
    assert demo.source == "imported" and demo.meta["format"] == "eqa" and demo.meta["eqa_question"] == "what colour is the bed?"
    assert demo.actions == SCRIPT and demo.house_id == "two_rooms"
    for p, q in zip(demo.poses, world["poses"]):
        assert (p[0], p[1]) == (q.x_m, q.y_m) and abs(p[2] - q.yaw_rad) < 1e-12


def test_import_of_our_own_schema_checks_the_house_hash(world, tmp_path):
    demos, report = import_demos([world["all_file"]], world["houses"])
    assert report["kept"] == 4 and {d.source for d in demos} == {"imported", "oracle"}
    edited = tmp_path / "houses"
    house = two_rooms().model_copy(update={"wall_height_m": 2.6})
    save(house, edited)
    _, report = import_demos([world["all_file"]], edited)
    assert report["kept"] == 0 and report["dropped_by_reason"] == {"house changed": 2, "unknown house": 2}  # box is not there
    with pytest.raises(ExploreNavError, match="import file not found"):
        import_demos([tmp_path / "missing.json"], world["houses"])


# -- replay and dataset ------------------------------------------------------------------------------
def test_replay_reproduces_imported_poses_exactly_and_drops_divergent_demos(world):
    rep = world["replay"]
    assert rep["demos"] == 4 and rep["kept"] == 3
    assert len(rep["dropped"]) == 1 and rep["dropped"][0]["index"] == 3 and "diverged at step 50" in rep["dropped"][0]["reason"]
    assert rep["max_divergence_m"] == 0.0
    ds = DemoDataset(world["dataset"])
    assert len(ds) == 3 and ds.num_steps() == rep["steps"]
    steps = ds.demo(0)
    walked = world["poses"]
    assert [tuple(p) for p in steps["pose"]] == [tuple(p) for p in walked[:-1]]  # bit-exact, yaw included
    assert tuple(ds.entries[0]["final_pose"]) == tuple(walked[-1])
    assert [ACTION_NAMES[a] for a in steps["action"]] == SCRIPT
    assert steps["bump"][-1] == 1 and ds.entries[0]["collisions"] >= 1
    for k, demo in enumerate(world["oracle"], start=1):  # oracle demos replay exactly too
        assert [tuple(p) for p in ds.demo(k)["pose"]] == [tuple(p) for p in demo.poses[:-1]]


def test_dataset_windows_and_segments(world):
    ds = DemoDataset(world["dataset"])
    lengths = [e["length"] for e in ds.demos("train")]
    assert ds.demos("val") == [] and list(ds.windows("val", 2, 5, np.random.default_rng(0))) == []
    k, t = 3, 20
    windows = list(ds.windows("train", window_segments=k, seq_len=t))
    assert len(windows) == ds.num_windows("train", k, t) == sum(-(-n // (k * t)) for n in lengths)
    w = windows[0]
    for key in ("rgb", "coarse_map", "fine_map"):
        assert w[key].shape == (k, t, 80, 80, 3) and w[key].dtype == np.uint8
    assert w["bump"].shape == (k, t, 1) and w["bump"].dtype == np.float32
    assert w["action"].shape == (k, t) and w["action"].dtype == np.int64
    assert w["mask"].shape == (k, t) and w["mask"].dtype == bool
    # Unshuffled windows of demo 0, concatenated and unmasked, are exactly its actions.
    first = windows[: -(-lengths[0] // (k * t))]
    acts = np.concatenate([x["action"].reshape(-1)[x["mask"].reshape(-1)] for x in first])
    assert [ACTION_NAMES[a] for a in acts] == SCRIPT
    assert not first[-1]["mask"][-1, -1] and first[-1]["rgb"][-1, -1].max() == 0  # padding
    segs = list(ds.segments("train", seq_len=t, rng=np.random.default_rng(1)))
    assert len(segs) == ds.num_segments("train", t) and segs[0]["rgb"].shape == (t, 80, 80, 3)
    assert sum(int(s["mask"].sum()) for s in segs) == sum(lengths)
    shuffled = [x["action"].tolist() for x in ds.windows("train", k, t, np.random.default_rng(7))]
    assert sorted(shuffled) == sorted(x["action"].tolist() for x in windows) and shuffled != [x["action"].tolist() for x in windows]
    starts = ds.window_starts("train", k, t, np.random.default_rng(7))
    demo, start = starts[0]
    assert np.array_equal(ds.window(demo, start, k, t)["rgb"], next(ds.windows("train", k, t, np.random.default_rng(7)))["rgb"])
    halves = [list(ds.windows("train", k, t, np.random.default_rng(7), shard=(i, 2))) for i in range(2)]
    assert len(halves[0]) + len(halves[1]) == len(windows)
    with pytest.raises(ExploreNavError, match="unknown split 'test'"):
        next(ds.segments("test"))


def test_a_damaged_chunk_gives_a_one_line_error_naming_it(world, tmp_path):
    import shutil

    for damage in ("truncate", "flip"):
        copy = tmp_path / damage
        shutil.copytree(world["dataset"], copy)
        ds = DemoDataset(copy)
        entry = ds.demos("train")[0]
        chunk = copy / entry["chunks"][0]
        data = bytearray(chunk.read_bytes())
        if damage == "truncate":
            data = data[: len(data) // 2]
        else:  # inside the first member's compressed bytes, past its local header
            for i in range(200, 400):
                data[i] ^= 0xFF
        chunk.write_bytes(bytes(data))
        with pytest.raises(ExploreNavError, match="unreadable dataset chunk") as err:
            ds.steps(entry, 0, 10)
        assert str(chunk) in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("damage,where", [
    (lambda i: i.pop("chunk_steps"), "chunk_steps is missing"), (lambda i: i.__setitem__("demos", {}), "demos is not a list"),
    (lambda i: i["demos"][1].__setitem__("length", "long"), "demos[1].length is not a whole number"),
    (lambda i: i["demos"][0]["chunks"].append(None), "demos[0].chunks[1] is not a text"), (None, "unreadable demo dataset index"),
], ids=["no chunk_steps", "demos not a list", "length not a number", "chunk not a name", "not text"])
def test_a_damaged_dataset_index_is_a_one_line_error(world, tmp_path, damage, where):
    """What BC reads of index.json is checked on load: a damaged index names itself and the entry."""
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(world["dataset"], copy)
    index_file = copy / "index.json"
    if damage is None:
        index_file.write_bytes(b"\xff\xfe{")
    else:
        index = json.loads(index_file.read_text())
        damage(index)
        index_file.write_text(json.dumps(index))
    with pytest.raises(ExploreNavError, match=re.escape(where)) as err:
        DemoDataset(copy)
    assert str(index_file) in str(err.value) and "\n" not in str(err.value)


def test_replay_is_atomic_and_refuses_to_clobber(world, tmp_path, monkeypatch):
    import explorenav.demos.replay as replay_module

    out = tmp_path / "ds"
    lonely = tmp_path / "houses"
    save(box_room(5.0, 5.0), lonely)  # "box" changed, "two_rooms" missing
    with pytest.raises(ExploreNavError, match="no demo could be replayed"):
        replay_demos(world["all_file"], lonely, out, workers=1)
    assert not out.exists() and list(tmp_path.glob(".ds.*")) == []
    calls = []
    real = replay_module._write_chunk

    def crash_on_third_chunk(path, buf):
        calls.append(path)
        if len(calls) == 3:
            raise RuntimeError("disk on fire")
        real(path, buf)

    monkeypatch.setattr(replay_module, "_write_chunk", crash_on_third_chunk)
    with pytest.raises(RuntimeError, match="disk on fire"):
        replay_demos(world["all_file"], world["houses"], out, workers=1)
    assert not out.exists() and list(tmp_path.glob(".ds.*")) == []  # no dataset, no leftovers
    with pytest.raises(ExploreNavError, match="already exists"):
        replay_demos(world["all_file"], world["houses"], world["dataset"], workers=1)
    with pytest.raises(ExploreNavError, match="not a complete demo dataset"):
        (tmp_path / "empty").mkdir()
        DemoDataset(tmp_path / "empty")


# -- oracle generation -------------------------------------------------------------------------------
def test_generate_is_deterministic_and_long_enough(world):
    houses = world["houses"]
    a = generate_demos(houses, count=4, seed=3, workers=1, max_steps=150)
    assert [d.to_line() for d in a[:2]] == [d.to_line() for d in world["oracle"]]  # same seed, more demos: same prefix
    assert all(100 <= len(d) <= 150 for d in a)
    b = generate_demos(houses, count=4, seed=4, workers=1)
    assert [d.actions for d in a] != [d.actions for d in b]
    assert [d.house_id for d in b] == ["box", "two_rooms", "box", "two_rooms"]
    for d in b:
        assert 100 <= len(d) <= 1000 and d.source == "oracle" and d.meta["seed"] == 4
        assert d.house_sha256 == file_sha256(houses / f"{d.house_id}.json")
        assert d.poses == [tuple(p) for p in walk(load_house(houses / f"{d.house_id}.json"), d.start_pose, d.actions)]
    assert len({tuple(d.actions) for d in b}) == 4  # no two alike
    plan = plan_house(houses / "two_rooms.json")
    assert set(plan.goals) == {0, 1}


def test_generate_rejects_bad_arguments(tmp_path):
    with pytest.raises(ExploreNavError, match="no such house directory"):
        generate_demos(tmp_path / "nope", count=1)
    with pytest.raises(ExploreNavError, match="count must be at least 1"):
        generate_demos(tmp_path, count=0)


# -- recorder ----------------------------------------------------------------------------------------
def test_recorder_saves_a_valid_demo_from_scripted_keys(world, tmp_path):
    out = tmp_path / "human.jsonl"
    rec = Recorder(world["houses"] / "two_rooms.json", out, seed=5)
    keys = list("q" * 40 + "w" * 30) + ["u"] + list("e" * 20 + "a" * 5 + "d" * 5 + "s" * 3)
    for key in keys[:10]:
        assert rec.handle_key(key)
    assert rec.handle_key("x") and not out.exists() and "at least 100" in rec.message  # too short to save
    for key in keys[10:]:
        assert rec.handle_key(key)
    text = io.StringIO()
    Console(file=text, width=200, color_system="truecolor").print(rec.view())
    assert "▀" in text.getvalue() and "step 102" in text.getvalue()
    assert not rec.handle_key("x")
    (demo,) = read_demos(out)
    expected = ["turn_left"] * 40 + ["forward"] * 29 + ["turn_right"] * 20 + ["strafe_left"] * 5 + ["strafe_right"] * 5 + ["backward"] * 3
    assert demo.source == "human" and demo.actions == expected and demo.meta["undos"] == 1
    assert demo.poses == [tuple(p) for p in walk(world["house"], demo.start_pose, expected)]
    rec2 = Recorder(world["houses"] / "two_rooms.json", out, seed=6)
    for key in ["w"] * 100 + ["Q"]:
        rec2.handle_key(key)
    assert rec2.done and not rec2.saved and len(read_demos(out)) == 1
    out.write_text("garbage\n")
    with pytest.raises(ExploreNavError, match="line 1: malformed JSON"):
        Recorder(world["houses"] / "two_rooms.json", out)


# -- tools -------------------------------------------------------------------------------------------
def test_stats_and_drawing(world, tmp_path):
    stats = demo_stats(world["all_file"])
    assert stats["count"] == 4 and stats["length"]["min"] >= 100 and stats["sources"] == {"imported": 1, "oracle": 3}
    assert sum(stats["actions"].values()) == stats["steps"]
    png = tmp_path / "demo.png"
    info = draw_demo(world["all_file"], 0, world["houses"], png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and info["house_id"] == "two_rooms"
    with pytest.raises(ExploreNavError, match="no demo with index 9"):
        draw_demo(world["all_file"], 9, world["houses"], png)


def test_replay_with_passable_doors_draws_panels_along_the_same_poses(world, tmp_path):
    """The door-trained agent's demos: the same walks, door panels in view, nothing blocks them."""
    out = tmp_path / "passable"
    report = replay_demos(world["all_file"], world["houses"], out, workers=1, val_fraction=0.0, door_mode="passable")
    assert report["kept"] == world["replay"]["kept"]
    index = json.loads((out / "index.json").read_text())
    open_index = json.loads((world["dataset"] / "index.json").read_text())
    assert index["door_mode"] == "passable" and open_index["door_mode"] is None
    changed = 0
    for a, b in zip(open_index["demos"], index["demos"]):
        assert a["chunks"] == b["chunks"]
        for chunk in a["chunks"]:
            x, y = np.load(world["dataset"] / chunk), np.load(out / chunk)
            np.testing.assert_array_equal(x["pose"], y["pose"])  # passable: no move is blocked by a panel
            changed += int((x["rgb"] != y["rgb"]).any(axis=(1, 2, 3)).sum())
    assert changed > 0  # the panels are drawn in some frames
    with pytest.raises(ExploreNavError, match="door_mode must be open, passable or closed, got 'ajar'"):
        replay_demos(world["all_file"], world["houses"], tmp_path / "ajar", workers=1, door_mode="ajar")
    assert not (tmp_path / "ajar").exists()
