"""The localisation task: match goal images against the views along an agent's exploration (paper App. A)."""

from __future__ import annotations

import csv
import io
import json
import time
from pathlib import Path

import numpy as np

from explorenav.agents import agent_label
from explorenav.io import write_json_atomic, write_text_atomic
from explorenav.tasks.downstream.exploration import explore
from explorenav.tasks.downstream.jobs import DownstreamSetup, HouseJob, check_job_paths, result_folder, run_and_summarise, threads_per_worker


LOC_REPORT_M = ("0.5", "1.0", "2.0", "3.0", "5.0")


def localize_house(job: HouseJob) -> None:
    from explorenav.houses.schema import load_house
    from explorenav.tasks.localization import TOP_K, localize, make_extractor, render_views

    t0 = time.perf_counter()
    exp = explore(job.agent, job.entry, job.explore_steps, Path(job.explore_path), job.door_mode)
    t1 = time.perf_counter()
    extractor = make_extractor(job.features, job.weights, job.threads)
    house = load_house(job.entry["house_file"])
    goals = np.array([q["goal_pose"] for q in job.entry["queries"]], dtype=np.float64)
    exp_images = render_views(house, job.door_mode, extractor.image_size, exp.poses)
    goal_images = render_views(house, job.door_mode, extractor.image_size, goals)
    t2 = time.perf_counter()
    res = localize(extractor, exp_images, exp.poses[:, :2], goal_images, goals[:, :2], TOP_K)
    t3 = time.perf_counter()
    queries = [
        {
            "index": q["index"],
            "goal_pose": q["goal_pose"],
            "match_index": res["index"][i].tolist(),
            "match_xy": np.round(exp.poses[res["index"][i], :2], 4).tolist(),
            "similarity": np.round(res["similarity"][i], 5).tolist(),
            "error_top1_m": round(float(res["error_top1_m"][i]), 4),
            "error_top5_m": round(float(res["error_topk_m"][i]), 4),
        }
        for i, q in enumerate(job.entry["queries"])
    ]
    write_json_atomic(
        job.path,
        {
            "task": "localization",
            "agent": job.agent,
            "made_by": job.made_by,
            "house_id": job.entry["house_id"],
            "features": job.features,
            "image_size": extractor.image_size,
            "top_k": TOP_K,
            "queries_digest": job.digest,
            "queries_source": job.entry["source"],
            "experience_frames": int(len(exp.poses)),
            "explore": {k: exp.meta[k] for k in ("true_coverage_m2", "collisions")},
            "queries": queries,
            "seconds": {"explore": round(t1 - t0, 2), "render": round(t2 - t1, 2), "embed_match": round(t3 - t2, 2)},
        },
    )


def plan_localization(
    agent: str, setup: DownstreamSetup = DownstreamSetup(), *, features: str | None = None, weights: str | Path | None = None, console=None
) -> tuple[Path, list[HouseJob]]:
    """The results folder and per-house jobs of `run_localization` (same arguments); runs nothing.

    `features`: one of explorenav.tasks.localization.FEATURES (default colour-layout);
    resnet18-imagenet needs `weights`, a torchvision resnet18 state dict file.
    """
    from explorenav.tasks.results import agent_identity
    from explorenav.tasks.localization import DEFAULT_FEATURES, check_features

    label = setup.check(agent)
    identity = agent_identity(agent)
    features = features or DEFAULT_FEATURES
    check_features(features, weights)
    entries = setup.entries(console)
    explore_dir = setup.explore_dir(label)
    out = setup.out_dir("localization", label)
    jobs = [
        HouseJob(
            task="localization",
            agent=agent,
            entry=e,
            path=str(result_folder(out, "localization", features) / f"{e['house_id']}.json"),
            explore_path=str(explore_dir / f"{e['house_id']}.npz"),
            explore_steps=setup.explore_steps,
            door_mode=setup.door_mode,
            features=features,
            weights=None if weights is None else str(weights),
            threads=threads_per_worker(setup.workers),
            identity=identity,
        )
        for e in entries
    ]
    check_job_paths(jobs, result_folder(out, "localization", features), explore_dir)
    return out, jobs


def run_localization(
    agent: str, setup: DownstreamSetup = DownstreamSetup(), *, features: str | None = None, weights: str | Path | None = None, console=None
) -> dict:
    """Localisation of goal images after `agent` explored each house of `setup`; writes OUT (default
    RESULTS/localization/AGENT). Returns the summary (also written to OUT/summary.json, curves to OUT/curve.csv).
    """
    out, jobs = plan_localization(agent, setup, features=features, weights=weights, console=console)
    title = f"localization: {agent_label(agent)} ({jobs[0].features})"
    return run_and_summarise(agent, out, jobs, localize_house, summarise_localization, title, setup.workers, console)


def summarise_localization(out: Path, jobs: list[HouseJob], meta: dict) -> dict:
    """Merge the house files of `jobs` into OUT/summary.json (by feature set) and OUT/curve.csv."""
    from explorenav.tasks.localization import THRESHOLDS_M, success_curve

    files = [json.loads(Path(j.path).read_text()) for j in jobs]
    top1 = [q["error_top1_m"] for f in files for q in f["queries"]]
    top5 = [q["error_top5_m"] for f in files for q in f["queries"]]
    c1, c5 = success_curve(top1), success_curve(top5)
    at = {t: {"top1": round(c1[THRESHOLDS_M.index(float(t))], 4), "top5": round(c5[THRESHOLDS_M.index(float(t))], 4)} for t in LOC_REPORT_M}
    entry = {
        "houses": len(files),
        "queries": len(top1),
        "image_size": files[0]["image_size"],
        "experience_frames_mean": round(float(np.mean([f["experience_frames"] for f in files])), 1),
        "explore_coverage_m2_mean": round(float(np.mean([f["explore"]["true_coverage_m2"] for f in files])), 2),
        "median_error_top1_m": round(float(np.median(top1)), 3),
        "at": at,
        "curve": {"thresholds_m": list(THRESHOLDS_M), "top1": [round(v, 4) for v in c1], "top5": [round(v, 4) for v in c5]},
        "per_house": {
            f["house_id"]: {
                "coverage_m2": f["explore"]["true_coverage_m2"],
                "top1_1m": round(float(np.mean([q["error_top1_m"] <= 1.0 for q in f["queries"]])), 3),
                "top5_1m": round(float(np.mean([q["error_top5_m"] <= 1.0 for q in f["queries"]])), 3),
                "seconds": f["seconds"],
            }
            for f in files
        },
    }
    summary_path = out / "summary.json"
    old = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    by_features = {**old.get("by_features", {}), jobs[0].features: entry}
    summary = {"task": "localization", **{k: v for k, v in meta.items()}, "by_features": dict(sorted(by_features.items()))}
    write_json_atomic(summary_path, summary)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(("features", "threshold_m", "top1", "top5"))
    for name, e in summary["by_features"].items():
        c = e["curve"]
        w.writerows((name, t, a, b) for t, a, b in zip(c["thresholds_m"], c["top1"], c["top5"]))
    write_text_atomic(out / "curve.csv", buf.getvalue())
    return summary
