"""The localisation task: match goal images against the views along an agent's exploration (paper App. A).

The experience set is the exploration trajectory: every pose of the episode
(1501 for 1500 steps) with the RGB view there. Views are rendered at the
feature extractor's resolution from the recorded true poses (rendering is
deterministic, so this is the same as keeping a camera stream at that size;
the policy itself saw 80x80). A goal image is the RGB view at the goal pose.
Both are embedded; the estimate of the goal's location is the position of
the experience image most similar to it (cosine similarity), top-1; top-5
succeeds if any of the 5 most similar is within the threshold. Errors are
planar distances between positions (yaw is not scored).

Feature extractors (FEATURES):
- "resnet18-imagenet": the paper's: pooled 512-d features of ResNet-18 with
  torchvision's ImageNet weights (a file the user gives; never downloaded),
  224x224 input, ImageNet normalisation.
- "colour-layout" (the offline default): a fixed descriptor, the 64x64 view
  area-averaged to 8x8 cells in CIE Lab, with the image's mean L removed; it
  keeps what this simulator's images carry (per-room colours of walls and
  floors, furniture colours, and where the floor/wall boundary sits, which
  encodes distance).
- "resnet18-random": the same ResNet-18 with a fixed random initialisation
  (seed 0), 128x128 input: fixed random features (Burda et al. 2018).

colour-layout is the default: chosen on training houses only, against resnet18-random
(docs/findings.md has the numbers and the commands that make them).
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from explorenav.agents import agent_label
from explorenav.errors import ExploreNavError
from explorenav.houses.world import World
from explorenav.io import read_json_object, write_json_atomic, write_text_atomic
from explorenav.tasks.downstream.exploration import explore
from explorenav.tasks.downstream.house_jobs import DownstreamSetup, HouseJob, check_job_paths, result_folder, run_and_summarise, threads_per_worker


TOP_K = 5
THRESHOLDS_M = tuple(round(0.1 * i, 1) for i in range(51))  # 0 to 5 m
DEFAULT_FEATURES = "colour-layout"
FEATURES = ("colour-layout", "resnet18-imagenet", "resnet18-random")


class FeatureExtractor(Protocol):
    name: str
    image_size: int

    def embed(self, images: np.ndarray) -> np.ndarray:
        """(N, S, S, 3) uint8 RGB at image_size -> (N, D) float32 with unit rows."""


def _unit_rows(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float32)
    return x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-8)


class ColourLayout:
    """Area-averaged grid x grid CIE Lab thumbnail, mean lightness removed, channels weighted; see the module docstring."""

    def __init__(self, grid: int = 8, image_size: int = 64, chroma_weight: float = 1.0, remove_mean: bool = True):
        self.grid, self.image_size = grid, image_size
        self.chroma_weight, self.remove_mean = chroma_weight, remove_mean
        self.name = "colour-layout"

    def embed(self, images: np.ndarray) -> np.ndarray:
        images = np.asarray(images, dtype=np.uint8)
        out = np.empty((len(images), self.grid * self.grid * 3), np.float32)
        for i, img in enumerate(images):
            small = cv2.resize(img, (self.grid, self.grid), interpolation=cv2.INTER_AREA)
            lab = cv2.cvtColor(small.astype(np.float32) / 255.0, cv2.COLOR_RGB2LAB)  # L in [0, 100], a/b ~ [-128, 127]
            if self.remove_mean:
                lab[..., 0] -= lab[..., 0].mean()  # lighting level is not a place
            lab[..., 1:] *= self.chroma_weight
            out[i] = lab.ravel()
        return _unit_rows(out)


class ResNetFeatures:
    """Pooled 512-d ResNet-18 features (explorenav.learn.resnet) of ImageNet-normalised images."""

    def __init__(self, name: str, image_size: int, weights: str | Path | None = None, threads: int | None = None, batch: int = 64):
        import torch

        from explorenav.learn.resnet import load_imagenet_weights, resnet18

        if threads is not None:
            torch.set_num_threads(threads)
        torch.manual_seed(0)
        self.model = resnet18()
        if weights is not None:
            load_imagenet_weights(self.model, weights)
        self.model.eval()
        self.name, self.image_size, self.batch = name, image_size, batch

    def embed(self, images: np.ndarray) -> np.ndarray:
        import torch

        from explorenav.learn.resnet import imagenet_normalize

        feats = []
        with torch.inference_mode():
            for i in range(0, len(images), self.batch):
                x = torch.from_numpy(np.ascontiguousarray(images[i : i + self.batch]))
                feats.append(self.model.features(imagenet_normalize(x)).numpy())
        return _unit_rows(np.concatenate(feats) if feats else np.zeros((0, 512), np.float32))


def check_features(name: str, weights: str | Path | None) -> None:
    """One-line errors for an unknown extractor or missing ImageNet weights, before any work starts."""
    if name not in FEATURES:
        raise ExploreNavError(f"unknown features {name!r} (known: {', '.join(FEATURES)})")
    if name == "resnet18-imagenet":
        if weights is None:
            raise ExploreNavError(
                "features resnet18-imagenet need ImageNet weights: pass --weights PATH to a torchvision resnet18 state dict "
                "(e.g. resnet18-f37072fd.pth); ExploreNav never downloads them"
            )
        if not Path(weights).is_file():
            raise ExploreNavError(f"ImageNet weights {weights}: no such file (a torchvision resnet18 state dict is needed)")
    elif weights is not None:
        raise ExploreNavError(f"--weights applies to features resnet18-imagenet only, not {name!r}")


def make_extractor(name: str, weights: str | Path | None = None, threads: int | None = None) -> FeatureExtractor:
    check_features(name, weights)
    if name == "colour-layout":
        return ColourLayout()
    if name == "resnet18-imagenet":
        return ResNetFeatures(name, 224, weights, threads)
    return ResNetFeatures(name, 128, None, threads)


# -- matching and scoring -------------------------------------------------------------------------
def nearest_neighbours(query: np.ndarray, database: np.ndarray, k: int = TOP_K) -> tuple[np.ndarray, np.ndarray]:
    """(Q, k) indices into `database` of the most cosine-similar rows, best first, and their similarities.

    Rows are normalised here, so any non-zero features work. Ties keep the lower index.
    """
    q, db = _unit_rows(query), _unit_rows(database)
    if len(db) == 0:
        raise ValueError("empty experience set")
    k = min(k, len(db))
    sim = q @ db.T
    idx = np.argsort(-sim, axis=1, kind="stable")[:, :k]
    return idx, np.take_along_axis(sim, idx, axis=1)


def localization_errors(goal_xy: np.ndarray, database_xy: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """(Q, k) planar distance from each goal to the position of each of its k matches."""
    goal_xy, database_xy = np.asarray(goal_xy, float), np.asarray(database_xy, float)
    return np.linalg.norm(database_xy[idx] - goal_xy[:, None, :], axis=2)


def success_curve(errors_m, thresholds_m=THRESHOLDS_M) -> list[float]:
    """Fraction of errors <= each threshold."""
    e = np.asarray(errors_m, float)
    if e.size == 0:
        return [math.nan for _ in thresholds_m]
    return [float(np.mean(e <= t + 1e-9)) for t in thresholds_m]


def render_views(world: World, size: int, poses) -> np.ndarray:
    """(N, size, size, 3) uint8 RGB views of `world` at (x, y, yaw) poses."""
    from explorenav.camera import CameraModel
    from explorenav.sim.scene import Scene

    scene = Scene(world, CameraModel(size))
    try:
        return np.stack([scene.render(*map(float, p))[0] for p in poses]) if len(poses) else np.zeros((0, size, size, 3), np.uint8)
    finally:
        scene.close()


def localize(extractor: FeatureExtractor, experience_images, experience_xy, goal_images, goal_xy, k: int = TOP_K) -> dict:
    """Match goal images against the experience set: per goal its top-k indices, similarities and errors."""
    idx, sim = nearest_neighbours(extractor.embed(goal_images), extractor.embed(experience_images), k)
    err = localization_errors(goal_xy, experience_xy, idx)
    return {"index": idx, "similarity": sim, "errors_m": err, "error_top1_m": err[:, 0], "error_topk_m": err.min(axis=1)}


# -- the task -------------------------------------------------------------------------------------
LOC_REPORT_M = ("0.5", "1.0", "2.0", "3.0", "5.0")


def localize_house(job: HouseJob) -> None:
    t0 = time.perf_counter()
    exp = explore(job.agent, job.entry, job.explore_steps, Path(job.explore_path), job.door_mode)
    t1 = time.perf_counter()
    extractor = make_extractor(job.features, job.weights, job.threads)
    world = job.world()
    goals = np.array([q["goal_pose"] for q in job.entry["queries"]], dtype=np.float64)
    exp_images = render_views(world, extractor.image_size, exp.poses)
    goal_images = render_views(world, extractor.image_size, goals)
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

    `features`: one of FEATURES (default colour-layout);
    resnet18-imagenet needs `weights`, a torchvision resnet18 state dict file.
    """
    from explorenav.tasks.results import agent_identity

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
    previous_by_features(out)  # a damaged summary is refused before any house runs
    title = f"localization: {agent_label(agent)} ({jobs[0].features})"
    return run_and_summarise(agent, out, jobs, localize_house, summarise_localization, title, setup.workers, console)


def previous_by_features(out: Path) -> dict:
    """The by_features table of OUT/summary.json ({} when there is none): the other feature sets' results, which a
    run keeps. A damaged summary is a one-line error, never dropped silently."""
    summary_path = Path(out) / "summary.json"
    if not summary_path.exists():
        return {}
    old = read_json_object(summary_path)
    if old is None or not isinstance(old.get("by_features"), dict):
        raise ExploreNavError(f"{summary_path}: not a localization summary (no by_features table); move it away and run again "
                              "(the per-house results are kept, so each feature set's summary is rebuilt without rerunning them)")
    return old["by_features"]


def summarise_localization(out: Path, jobs: list[HouseJob], meta: dict) -> dict:
    """Merge the house files of `jobs` into OUT/summary.json (by feature set) and OUT/curve.csv."""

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
    by_features = {**previous_by_features(out), jobs[0].features: entry}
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
