"""The benchmark episode set: the same houses and start poses for every agent.

20 test houses x 5 seeded start poses = 100 episodes (paper §4.2). The set is
written once to a JSON file and reused; each entry pins the house file's
SHA-256, so a regenerated or edited house is caught instead of silently
changing the benchmark.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from explorenav.errors import ExploreNavError
from explorenav.houses.schema import house_files
from explorenav.io import file_sha256, is_finite_number, write_json_atomic

EPISODES_SCHEMA = "explorenav.episodes"
EPISODES_VERSION = 2  # 2: start poses from the env's own start stream (explorenav.seeding)
DEFAULT_EPISODES_FILE = Path("data/episodes/test_coverage.json")
TRAIN_EPISODES_FILE = Path("data/episodes/train_coverage.json")  # eval --split train: the same draw on the training houses


STARTS_PER_HOUSE = 5  # the benchmark: 5 start poses in each of the 20 test houses


def make_episode_set(house_dir: Path, starts_per_house: int = STARTS_PER_HOUSE, seed: int = 0) -> dict:
    """Draw `starts_per_house` start poses per house with the env's own start sampler."""
    from explorenav.env.explore_env import ExploreNavEnv

    episodes = []
    for h, path in enumerate(house_files(house_dir)):
        env = ExploreNavEnv(houses=(str(path),))
        for j in range(starts_per_house):
            _, info = env.reset(seed=seed * 1_000_003 + h * 1000 + j)
            episodes.append(
                {
                    "index": len(episodes),
                    "house_id": info["house_id"],
                    "house_file": str(path),
                    "house_sha256": file_sha256(path),
                    "start_pose": [round(v, 6) for v in info["pose"]],
                }
            )
        env.close()
    return {"schema": EPISODES_SCHEMA, "version": EPISODES_VERSION, "seed": seed, "house_dir": str(house_dir), "episodes": episodes}


def read_pinned_set(path: Path, schema: str, version: int, what: str, entries_key: str) -> dict:
    """Read a benchmark set file (episodes or queries) and check that every house still matches its pinned hash."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ExploreNavError(f"{path}: {what} not found") from None
    except json.JSONDecodeError as err:
        raise ExploreNavError(f"{path}: malformed JSON at line {err.lineno}: {err.msg}") from None
    except (OSError, UnicodeDecodeError) as err:  # a folder, unreadable, not text
        raise ExploreNavError(f"{path}: unreadable {what} ({type(err).__name__}); delete it to rebuild it") from None
    if not isinstance(data, dict) or data.get("schema") != schema or data.get("version") != version:
        raise ExploreNavError(f"{path}: not an ExploreNav {what} of this version (schema {schema} v{version}); delete it to rebuild it")
    entries = data.get(entries_key)
    if not isinstance(entries, list) or not entries:
        raise ExploreNavError(f"{path}: no {entries_key} in the {what}; delete it to rebuild it")
    for k, entry in enumerate(entries):
        if not isinstance(entry, dict) or not all(isinstance(entry.get(key), str) for key in ("house_file", "house_id", "house_sha256")):
            raise ExploreNavError(f"{path}: {entries_key}[{k}] lacks its house_file, house_id or house_sha256; delete the set to rebuild it")
        house = Path(entry["house_file"])
        if not house.exists():
            raise ExploreNavError(f"{path}: house {entry['house_id']} needs {house}, which is missing (run `explorenav houses generate`)")
        if file_sha256(house) != entry["house_sha256"]:
            raise ExploreNavError(f"{path}: {house} changed since the {what} was made; delete the set to rebuild it")
    return data


def load_episode_set(path: Path) -> list[dict]:
    """Read and check an episode set; every house must still match its recorded hash."""
    episodes = read_pinned_set(path, EPISODES_SCHEMA, EPISODES_VERSION, "episode set", "episodes")["episodes"]
    seen = set()
    for k, ep in enumerate(episodes):
        index, pose = ep.get("index"), ep.get("start_pose")
        if not isinstance(index, int) or isinstance(index, bool) or index < 0 or index in seen:
            raise ExploreNavError(f"{path}: episodes[{k}] has index {index!r}, not a distinct episode index >= 0; delete the set to rebuild it")
        seen.add(index)
        if not isinstance(pose, list) or len(pose) != 3 or not all(map(is_finite_number, pose)):
            raise ExploreNavError(f"{path}: episode {index} has start_pose {pose!r}, not (x_m, y_m, yaw_rad); delete the set to rebuild it")
    return episodes


def ensure_episode_set(path: Path, house_dir: Path) -> list[dict]:
    """Load the set at `path`, creating it from `house_dir` the first time."""
    if not Path(path).exists():
        write_json_atomic(path, make_episode_set(house_dir))
    return load_episode_set(path)


def rotated_episode_set(episodes: list[dict], angle_deg: float, house_out_dir: Path) -> list[dict]:
    """The episodes on their houses turned on the floor by `angle_deg` about each house's centre, with
    each start pose moved along (explorenav.houses.geometry.rotated_house): the same episodes, as an
    agent that maps in its own frame must see them. The turned houses are written to `house_out_dir`."""
    import math

    from explorenav.houses.geometry import rotated_house, rotated_pose
    from explorenav.houses.schema import load_house
    from explorenav.io import write_text_atomic

    angle = math.radians(angle_deg)
    out, written = [], {}
    for ep in episodes:
        house = load_house(ep["house_file"])
        if ep["house_file"] not in written:
            path = Path(house_out_dir) / Path(ep["house_file"]).name
            write_text_atomic(path, rotated_house(house, angle).model_dump_json(by_alias=True, indent=1) + "\n")
            written[ep["house_file"]] = path
        path = written[ep["house_file"]]
        pose = rotated_pose(tuple(ep["start_pose"]), house, angle)
        out.append({**ep, "house_file": str(path), "house_sha256": file_sha256(path), "start_pose": [round(v, 6) for v in pose]})
    return out
