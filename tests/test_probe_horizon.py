"""`explorenav probe horizon` on hand-made episode files in the two-room house: the window numbers are the
ones the hand-made trajectories imply."""

from __future__ import annotations

import json

import pytest
from conftest import cli_error, save, two_rooms
from typer.testing import CliRunner

from explorenav.cli import app
from explorenav.io import file_sha256, write_json_atomic
from explorenav.tasks.evaluate import episode_digest

runner = CliRunner()

# Rooms [0,4]x[0,3] (0) and [4,8]x[0,3] (1). 8 steps, windows of 4: steps 1-4 in room 0 (a turn in place at
# step 1, back to the start cell at step 3), then room 1, back into room 0 at step 7 and into room 1 again.
X_A = [1.0, 1.0, 1.6, 1.0, 3.0, 5.0, 5.0, 3.0, 5.0]
COV_A = [1, 2, 3, 4, 5, 8, 9, 9.5, 10]
BUMPS_A = [0, 0, 1, 1, 1, 1, 2, 2, 3]
# Stays in room 0, coverage growing by 1 m² a step.
X_B = [1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0]
COV_B = [2, 3, 4, 5, 6, 7, 8, 9, 10]


def episode(house_path, house_id, xs, cov, bumps, index=0):
    start = [xs[0], 1.5, 0.0]
    digest = episode_digest({"house_sha256": file_sha256(house_path), "start_pose": start, "index": index})
    return {"house_id": house_id, "index": index, "run": 0, "start_pose": start, "steps": len(xs) - 1, "agent": "hand",
            "fingerprint": {"episode": digest}, "true_coverage_m2": cov, "coverage_m2": cov, "collisions": bumps,
            "trajectory": [[x, 1.5, 0.0] for x in xs]}  # fmt: skip


@pytest.fixture
def fixture(tmp_path):
    house = two_rooms()
    houses = tmp_path / "houses"
    path = save(house, houses / "train")
    a, b = tmp_path / "agent_a", tmp_path / "agent_b"
    write_json_atomic(a / "eta_0.00" / "run0" / "ep000.json", episode(path, house.id, X_A, COV_A, BUMPS_A))
    write_json_atomic(b / "eta_0.00" / "run0" / "ep000.json", episode(path, house.id, X_B, COV_B, [0] * 9))
    return tmp_path, houses, a, b, path


def report(*args):
    r = runner.invoke(app, ["probe", "horizon", *map(str, args), "--window", "4", "--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def test_windows_are_what_the_hand_made_trajectory_implies(fixture):
    _, houses, a, b, _ = fixture
    rep = report(a, b, "--house-dir", houses)
    ag, bg = rep["agents"]
    w1, w2 = ag["windows"]
    assert (w1["start"], w1["end"], w2["start"], w2["end"]) == (0, 4, 4, 8)
    assert (w1["coverage_gain_m2"], w2["coverage_gain_m2"]) == (4, 5)
    assert (w1["collisions"], w2["collisions"]) == (1, 2)
    assert (w1["distance_m"], w2["distance_m"]) == (pytest.approx(3.2), pytest.approx(6.0))
    assert (w1["rooms_entered"], w2["rooms_entered"]) == (1, 2)
    assert (w1["start_room_share"], w2["start_room_share"]) == (1.0, 0.25)
    assert (w1["seen_room_share"], w1["new_room_share"]) == (1.0, 0.0)
    assert (w2["seen_room_share"], w2["new_room_share"]) == (0.25, 0.75)  # step 7 back in room 0; 5, 6, 8 in room 1, new in it
    assert (w1["room_return_share"], w2["room_return_share"]) == (0.0, 0.5)  # steps 7 and 8 come back to a room left before
    assert (w1["cell_seen_share"], w2["cell_seen_share"]) == (0.5, 0.75)  # steps 1 and 3; steps 6, 7, 8
    assert (w1["cell_return_share"], w2["cell_return_share"]) == (0.25, 0.5)  # the turn in place at step 1 is no return
    assert (w1["new_cells"], w2["new_cells"]) == (2, 1)
    assert ag["step_to_share_of_final"]["50"]["median"] == 4 and ag["step_to_share_of_final"]["90"]["median"] == 6
    assert ag["rooms_entered"]["mean"] == 2 and ag["rooms_never_entered_share"]["mean"] == 0 and ag["episodes_every_room_entered"] == 1
    assert ag["start_room_share"] == pytest.approx(5 / 8, abs=1e-4)
    # the second agent never leaves the start room: half the rooms (and half the floor) never entered
    assert bg["rooms_entered"]["mean"] == 1 and bg["rooms_never_entered_share"]["mean"] == 0.5
    assert bg["rooms_never_entered_area_share"]["mean"] == pytest.approx(0.5)
    assert [w["start_room_share"] for w in bg["windows"]] == [1.0, 1.0] and bg["windows"][1]["new_room_share"] == 0
    assert bg["step_to_share_of_final"]["50"]["median"] == 3 and bg["step_to_share_of_final"]["90"]["median"] == 7
    assert set(ag["per_house"]) == set(bg["per_house"]) == {"two_rooms"}


def test_run_reads_only_that_runs_episodes(fixture):
    _, houses, a, _, path = fixture
    second = {**episode(path, "two_rooms", X_B, COV_B, [0] * 9), "run": 1}  # run 1 of agent A stays in the start room
    write_json_atomic(a / "eta_0.00" / "run1" / "ep000.json", second)
    assert report(a, "--house-dir", houses)["agents"][0]["episodes"] == 2
    only0 = report(a, "--house-dir", houses, "--run", "0")
    assert only0["runs"] == [0] and only0["agents"][0]["episodes"] == 1 and only0["agents"][0]["rooms_entered"]["mean"] == 2
    only1 = report(a, "--house-dir", houses, "--run", "1")["agents"][0]
    assert only1["rooms_entered"]["mean"] == 1
    assert "no episode files (eta_0.00/run{2}/ep*.json" in cli_error(["probe", "horizon", a, "--house-dir", houses, "--run", "2"])
    assert "--run must be a run number" in cli_error(["probe", "horizon", a, "--house-dir", houses, "--run", "-1"])


def test_json_prints_only_json_and_out_is_the_same_report(fixture):
    tmp, houses, a, _, _ = fixture
    out = tmp / "probe" / "h.json"
    r = runner.invoke(app, ["probe", "horizon", str(a), "--house-dir", str(houses), "--window", "4", "--json", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert r.stdout.lstrip().startswith("{") and json.loads(r.stdout) == json.loads(out.read_text())
    table = runner.invoke(app, ["probe", "horizon", str(a), "--house-dir", str(houses), "--window", "4"], terminal_width=250)
    assert table.exit_code == 0 and "room returns" in table.output


def test_bad_input_is_one_line_and_writes_nothing(fixture):
    tmp, houses, a, _, house_path = fixture
    out = tmp / "h.json"
    empty = tmp / "empty"
    empty.mkdir()
    assert "no episode files" in cli_error(["probe", "horizon", empty, "--house-dir", houses, "--out", out])
    shipped = tmp / "coverage_train" / "agent-ppo-last"  # a shipped result: its summary, not its episodes
    shipped.mkdir(parents=True)
    (shipped / "summary.json").write_text(json.dumps({"task": "coverage", "agent": "runs/x/ppo/last.pt", "steps": 1000, "runs": 1, "episodes": 100}))
    assert ("play them again with `explorenav eval --task coverage --agent runs/x/ppo/last.pt --steps 1000 --runs 1 --episodes 100 --split train"
            " --out runs/probe_inputs/coverage_train/agent-ppo-last`") in cli_error(["probe", "horizon", shipped, "--house-dir", houses, "--out", out])
    assert "no house file" in cli_error(["probe", "horizon", a, "--house-dir", tmp / "nowhere", "--out", out])
    house_path.write_text(house_path.read_text().replace("bedroom", "office"))  # not the house the episode was played in
    assert "edited or regenerated" in cli_error(["probe", "horizon", a, "--house-dir", houses, "--out", out])
    assert not out.exists()


def test_plot_draws_each_agents_path_of_the_episode_and_refuses_a_missing_one(fixture):
    import csv

    tmp, houses, a, b, _ = fixture
    plot = tmp / "plot"
    r = runner.invoke(app, ["probe", "horizon", str(a), str(b), "--house-dir", str(houses), "--window", "4", "--json",
                            "--plot", str(plot), "--plot-episode", "0", "--mark-step", "4"])  # fmt: skip
    assert r.exit_code == 0, r.output
    json.loads(r.stdout)  # the figure's line goes nowhere near stdout with --json
    assert {p.name for p in plot.iterdir()} == {"horizon_trajectories.png", "horizon_trajectories.pdf", "horizon_trajectories.csv"}
    rows = list(csv.DictReader((plot / "horizon_trajectories.csv").open()))
    by_agent = {name: [float(row["x_m"]) for row in rows if row["agent"] == name] for name in ("agent_a", "agent_b")}
    assert by_agent == {"agent_a": X_A, "agent_b": X_B}  # every point of each path, in step order
    assert [float(row["true_coverage_m2"]) for row in rows if row["agent"] == "agent_a"] == COV_A
    other = tmp / "plot2"
    assert "no episode 3 in run 0" in cli_error(["probe", "horizon", a, "--house-dir", houses, "--plot", other, "--plot-episode", "3"])
    assert "--plot-episode needs --plot" in cli_error(["probe", "horizon", a, "--house-dir", houses, "--plot-episode", "0"])
    assert not other.exists()
