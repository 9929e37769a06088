"""What skipping pose-graph optimisation costs: record frontier episodes, then compare poses and maps.

    python -m explorenav.tasks.slam_study --episodes 0,5,10 --etas 0.04,0.10 --out runs/slam_study

For each benchmark episode (data/episodes/test_coverage.json) and noise
level: FrontierAgent explores for `steps` steps while FrameRecorder keeps the
frames (OUT/frames/epNNN_etaE.frames.npz); then `reconstruct` runs with the
true, dead-reckoned and optimised poses (OUT/recon/epNNN_etaE/), and one row
per episode goes to OUT/study.json with the pose-graph scores (ATE, aligned
ATE, heading errors, closures and wrong closures) and the map IoUs. Frames
already recorded are reused. One process: it is meant for a handful of
episodes.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from explorenav.io import write_json_atomic
from explorenav.slam.frames import FrameRecorder

POSE_KINDS = ("true", "estimated", "optimized")


def record_frontier(episode: dict, eta: float, steps: int, path: Path, seed: int) -> Path:
    """Run FrontierAgent on one episode dict (house_file, start_pose) and save its frames to `path`."""
    from explorenav.agents.frontier import FrontierAgent
    from explorenav.env.explore_env import ExploreNavEnv

    env = ExploreNavEnv(houses=(episode["house_file"],), noise_eta=eta, max_steps=steps)
    agent = FrontierAgent(seed=seed)
    recorder = FrameRecorder(noise_eta=eta, house_file=episode["house_file"])
    obs, info = env.reset(seed=seed, options={"start_pose": tuple(episode["start_pose"])})
    agent.reset(obs, info)
    recorder.add(obs, info)
    for _ in range(steps):
        obs, _, _, _, info = env.step(agent.act(obs))
        recorder.add(obs, info)
    env.close()
    return recorder.save(path)


def study_row(frames_path: Path, out_dir: Path) -> dict:
    """Reconstruct one episode three ways; its pose-graph scores and map IoUs."""
    from explorenav.slam.reconstruct import reconstruct

    row: dict = {"frames": str(frames_path)}
    for kind in POSE_KINDS:
        report = reconstruct(frames_path, kind, out_dir)
        row[kind] = {"map": report["map"], "points": report["points"], "voxels": report["voxels"], "seconds": report["seconds"]}
        if kind == "optimized":
            pg = report["posegraph"]
            keys = ("closures", "ate_rmse_m", "aligned_ate_rmse_m", "heading_rmse_deg", "final_heading_error_deg", "seconds")
            row["posegraph"] = {k: pg[k] for k in keys}
    return row


def summary(rows: list[dict]) -> dict:
    """Medians per noise level: ATE reduction, map IoUs, closure counts."""
    out = {}
    for eta in sorted({r["noise_eta"] for r in rows}):
        rs = [r for r in rows if r["noise_eta"] == eta]
        ate = np.array([[r["posegraph"]["ate_rmse_m"][k] for k in ("dead_reckoning", "optimized")] for r in rs])
        cloud_free = np.array([[r[k]["map"]["cloud"]["iou_free"] for k in POSE_KINDS] for r in rs if r["true"]["map"]["cloud"]])
        out[f"{eta:.2f}"] = {
            "episodes": len(rs),
            "ate_rmse_m_median": {"dead_reckoning": float(np.median(ate[:, 0])), "optimized": float(np.median(ate[:, 1]))},
            "ate_reduction_median": float(np.median(1 - ate[:, 1] / np.maximum(ate[:, 0], 1e-9))),
            "iou_free_median": dict(zip(POSE_KINDS, np.median(cloud_free, axis=0).round(4).tolist())) if len(cloud_free) else None,
            "closures_accepted": sum(r["posegraph"]["closures"]["accepted"] for r in rs),
            "closures_accepted_wrong": sum(r["posegraph"]["closures"]["accepted_wrong"] for r in rs),
        }
    return out


def run_study(episodes: list[dict], etas: list[float], steps: int, out: Path) -> dict:
    rows = []
    for ep in episodes:
        for eta in etas:
            name = f"ep{ep['index']:03d}_eta{eta:.2f}"
            frames_path = out / "frames" / f"{name}.frames.npz"
            if not frames_path.exists():
                record_frontier(ep, eta, steps, frames_path, seed=10_000 + ep["index"])
            rows.append({"episode": name, "noise_eta": eta, **study_row(frames_path, out / "recon" / name)})
            print(name, json.dumps(rows[-1]["posegraph"]["ate_rmse_m"]), flush=True)
    result = {"steps": steps, "rows": rows, "summary": summary(rows)}
    write_json_atomic(out / "study.json", result)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", default="0,5,10", help="indices into the episode set")
    parser.add_argument("--etas", default="0.04,0.10")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--episodes-file", type=Path, default=Path("data/episodes/test_coverage.json"))
    parser.add_argument("--out", type=Path, default=Path("runs/slam_study"))
    args = parser.parse_args()
    from explorenav.tasks.episodes import load_episode_set

    all_eps = load_episode_set(args.episodes_file)
    eps = [all_eps[int(i)] for i in args.episodes.split(",")]
    result = run_study(eps, [float(e) for e in args.etas.split(",")], args.steps, args.out)
    print(json.dumps(result["summary"], indent=1))


if __name__ == "__main__":
    main()
