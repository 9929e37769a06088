"""3D reconstruction of a recorded episode and its 2D map, scored against the house.

`reconstruct(frames_path, poses, out_dir)`:
1. back-projects every depth frame with open3d (explorenav.slam.cloud: pinhole
   intrinsics, WORLD -> CAMERA extrinsics from the chosen poses), coloured
   from RGB, and unites the frames into one world cloud, voxel-down-sampled;
2. optionally fuses the frames into a TSDF volume (open3d
   ScalableTSDFVolume, or tiles of UniformTSDFVolume where the installed
   open3d's ScalableTSDFVolume is broken: see tsdf_mesh) and extracts a
   coloured triangle mesh;
3. projects the cloud to a 2D occupancy map on the env's grid (house bounds
   + 5 m, 0.05 m cells) with the map's height band: height < 0.2 m is FREE
   floor, [0.2, 1.8) m OCCUPIED, higher points dropped; obstacles overwrite
   floor; the free layer is closed 3x3 and the obstacle layer 5x5, as
   OccupancyMap closes each frame. For comparison it also builds the map the
   env itself would build from the same frames and poses (OccupancyMap,
   frame by frame, newest wins);
4. scores both maps against the true house map (house_raster().free).

Map IoU (both maps, free and occupied): over the region R of cells known in
this map OR in the map of the same kind built from the TRUE poses,
  iou_free     = |R ∩ map FREE ∩ truly free| / |R ∩ (map FREE ∪ truly free)|,
  iou_occupied = |R ∩ map OCCUPIED ∩ truly occupied| / |R ∩ (map OCCUPIED ∪ truly occupied)|.
R keeps coverage out of the score (unseen cells count for no map), while
drift is still charged twice: cells misplaced outside R_true are errors, and
cells of R_true left unknown or mislabelled are misses. With true poses, IoU
measures the map-making alone (rasterisation, closing, sensor reach).

Outputs in out_dir (P = true | estimated | optimized), written atomically:
  cloud_P.ply, mesh_P.ply (tsdf only), map_P.png (cloud map, north up,
  unknown white / free green / occupied blue), reconstruct_P.json (the
  report); for "optimized" also poses_optimized.csv and posegraph.json.
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import open3d as o3d

from explorenav.camera import CameraModel
from explorenav.constants import MAP_RES_M, OBSTACLE_MAX_HEIGHT_M, OBSTACLE_MIN_HEIGHT_M
from explorenav.errors import ExploreNavError
from explorenav.houses.draw import write_png
from explorenav.houses.schema import House
from explorenav.houses.world import World
from explorenav.io import atomic_path, write_json_atomic, write_text_atomic
from explorenav.mapping.egocentric import topdown_rgb
from explorenav.mapping.grid import GridSpec
from explorenav.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyMap, padded_spec
from explorenav.slam.cloud import frame_cloud, frames_cloud, o3d_intrinsic, rgbd_image, world_to_camera
from explorenav.slam.frames import Frames, load_frames, poses_csv
from explorenav.slam.posegraph import optimize, write_posegraph_json

POSE_SOURCES = ("true", "estimated", "optimized")
MAP_MARGIN_M = 5.0  # as the env's map: room for drifted poses beyond the walls
HOUSE_ROOT = Path("data/houses")
_KERNEL_FREE = np.ones((3, 3), np.uint8)  # OccupancyMap's closing kernels
_KERNEL_OCC = np.ones((5, 5), np.uint8)


# -- inputs -------------------------------------------------------------------------------------
def find_world(frames: Frames, house: str | Path | None = None) -> World | None:
    """The episode's house with its recorded door mode: `house` if given, else the recorded house file, else
    data/houses/*/ID.json; None if none."""
    if house is None:
        candidates = [Path(frames.house_file)] if frames.house_file else []
        candidates += sorted(HOUSE_ROOT.glob(f"*/{frames.house_id}.json"))
        house = next((path for path in candidates if path.is_file()), None)
    return None if house is None else World.load(house, frames.door_mode)


def map_spec(frames: Frames, house: House | None) -> GridSpec:
    """The env's map grid: house bounds + MAP_MARGIN_M at 0.05 m, padded as OccupancyMap pads it.

    Without the house, the true and estimated positions + MAP_MARGIN_M.
    """
    if house is not None:
        bounds = house.meta.bounds
    else:
        xy = np.concatenate([frames.true_poses[:, :2], frames.est_poses[:, :2]])
        bounds = (*xy.min(axis=0), *xy.max(axis=0))
    return padded_spec(GridSpec.covering(tuple(float(b) for b in bounds), MAP_RES_M, MAP_MARGIN_M))


def episode_poses(frames: Frames, which: str, **posegraph_options) -> tuple[np.ndarray, dict | None]:
    """(T, 3) poses of the chosen source and, for "optimized", the pose-graph report."""
    if which not in POSE_SOURCES:
        raise ExploreNavError(f"--poses must be one of {', '.join(POSE_SOURCES)}, got {which!r}")
    if which == "optimized":
        return optimize(frames, **posegraph_options)
    return frames.poses(which), None


# -- 2D maps ------------------------------------------------------------------------------------
def cloud_labels(points: np.ndarray, spec: GridSpec) -> np.ndarray:
    """(rows, cols) uint8 UNKNOWN/FREE/OCCUPIED from (N, 3) world points with the map's height band."""
    z = points[:, 2]
    row, col = spec.world_to_cell(points[:, 0], points[:, 1])
    keep = spec.contains(row, col) & (z < OBSTACLE_MAX_HEIGHT_M)
    row, col, z = row[keep], col[keep], z[keep]
    is_obstacle = z >= OBSTACLE_MIN_HEIGHT_M
    free = np.zeros(spec.shape, np.uint8)
    occ = np.zeros(spec.shape, np.uint8)
    free[row[~is_obstacle], col[~is_obstacle]] = 1
    occ[row[is_obstacle], col[is_obstacle]] = 1
    free = cv2.morphologyEx(free, cv2.MORPH_CLOSE, _KERNEL_FREE, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    occ = cv2.morphologyEx(occ, cv2.MORPH_CLOSE, _KERNEL_OCC, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    labels = np.full(spec.shape, UNKNOWN, np.uint8)
    labels[free.astype(bool)] = FREE
    labels[occ.astype(bool)] = OCCUPIED
    return labels


def occupancy_labels(frames: Frames, poses: np.ndarray, spec: GridSpec) -> np.ndarray:
    """(rows, cols) uint8 labels of the env's own map builder (OccupancyMap) fed the frames at `poses`."""
    occ = OccupancyMap(spec, frames.camera)
    for t in range(frames.num_frames):
        occ.update(frames.depth_m(t), *poses[t])
    return occ.labels


def true_pose_labels(frames: Frames, spec: GridSpec, voxel_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The reference maps of the IoU region: (cloud map, OccupancyMap map) from the true poses."""
    cloud, _ = frames_cloud(frames.depth_mm, None, frames.true_poses, frames.camera, voxel_m)
    return cloud_labels(np.asarray(cloud.points), spec), occupancy_labels(frames, frames.true_poses, spec)


def map_scores(labels: np.ndarray, truth_free: np.ndarray, reference_known: np.ndarray, cell_m2: float) -> dict:
    """IoU of FREE and OCCUPIED cells against the truth over R = known here | reference_known (module docstring)."""
    region = reference_known | (labels != UNKNOWN)

    def iou(pred: np.ndarray, truth: np.ndarray) -> float:
        union = int(np.count_nonzero((pred | truth) & region))
        return float(np.count_nonzero(pred & truth & region)) / union if union else 1.0

    free, occupied = labels == FREE, labels == OCCUPIED
    return {
        "iou_free": round(iou(free, truth_free), 4),
        "iou_occupied": round(iou(occupied, ~truth_free), 4),
        "known_m2": round(float(np.count_nonzero(labels)) * cell_m2, 2),
        "free_m2": round(float(np.count_nonzero(free)) * cell_m2, 2),
        "occupied_m2": round(float(np.count_nonzero(occupied)) * cell_m2, 2),
    }


# -- 3D outputs ---------------------------------------------------------------------------------
def tsdf_mesh(frames: Frames, poses: np.ndarray, voxel_m: float) -> tuple[o3d.geometry.TriangleMesh, str]:
    """A coloured mesh from the frames fused in a TSDF volume (truncation 4 voxels), and the backend used.

    open3d's ScalableTSDFVolume is used where it works; the open3d 0.20 wheel
    installed here returns empty meshes from it (even for a plane in front of
    the camera), so `scalable_tsdf_works()` probes it once, and otherwise the
    frames are fused into TSDF_TILE_M cubes of UniformTSDFVolume, allocated
    where the frames have points.
    """
    trunc = 4 * voxel_m
    intrinsic, h = o3d_intrinsic(frames.camera), frames.camera_height_m
    integration = o3d.pipelines.integration
    if scalable_tsdf_works():
        volume = integration.ScalableTSDFVolume(voxel_length=voxel_m, sdf_trunc=trunc, color_type=integration.TSDFVolumeColorType.RGB8)
        for t in range(frames.num_frames):
            volume.integrate(rgbd_image(frames.depth_mm[t], frames.rgb[t]), intrinsic, world_to_camera(poses[t], h))
        mesh, backend = volume.extract_triangle_mesh(), "ScalableTSDFVolume"
    else:
        mesh, backend = tiled_tsdf_mesh(frames, poses, voxel_m, trunc), "UniformTSDFVolume tiles"
    mesh.compute_vertex_normals()
    return mesh, backend


TSDF_TILE_M = 2.0
_KEY_BIAS = 1 << 20  # tile indices are shifted positive and packed 21 bits per axis
_KEY_MASK = (1 << 21) - 1


def tiled_tsdf_mesh(frames: Frames, poses: np.ndarray, voxel_m: float, trunc_m: float) -> o3d.geometry.TriangleMesh:
    """TSDF fusion into cubes of TSDF_TILE_M (plus one voxel of overlap, so no seams), each a UniformTSDFVolume.

    A frame is integrated into every tile within trunc_m of one of its points.
    """
    integration = o3d.pipelines.integration
    intrinsic, h = o3d_intrinsic(frames.camera), frames.camera_height_m
    resolution = int(round(TSDF_TILE_M / voxel_m)) + 1
    tiles: dict[tuple[int, int, int], integration.UniformTSDFVolume] = {}
    offsets = np.array(np.meshgrid(*[(-trunc_m, 0.0, trunc_m)] * 3)).reshape(3, -1).T  # (27, 3)
    for t in range(frames.num_frames):
        extrinsic = world_to_camera(poses[t], h)
        points = np.asarray(frame_cloud(frames.depth_mm[t], None, poses[t], frames.camera).points)
        if len(points) == 0:
            continue
        cells = np.floor((points[None, :, :] + offsets[:, None, :]).reshape(-1, 3) / TSDF_TILE_M).astype(np.int64) + _KEY_BIAS
        codes = np.unique((cells[:, 0] << 42) | (cells[:, 1] << 21) | cells[:, 2])  # one int per tile: a fast unique
        keys = np.stack([codes >> 42, (codes >> 21) & _KEY_MASK, codes & _KEY_MASK], axis=1) - _KEY_BIAS
        rgbd = rgbd_image(frames.depth_mm[t], frames.rgb[t])
        for key in map(tuple, keys.tolist()):
            if key not in tiles:
                origin = np.array(key, np.float64) * TSDF_TILE_M
                tiles[key] = integration.UniformTSDFVolume(
                    resolution * voxel_m, resolution, trunc_m, integration.TSDFVolumeColorType.RGB8, origin.reshape(3, 1)
                )
            tiles[key].integrate(rgbd, intrinsic, extrinsic)
    mesh = o3d.geometry.TriangleMesh()
    for volume in tiles.values():
        mesh += volume.extract_triangle_mesh()
    return mesh.remove_duplicated_vertices()


_SCALABLE_OK: bool | None = None


def scalable_tsdf_works() -> bool:
    """Whether open3d's ScalableTSDFVolume meshes a plane 2 m in front of a camera (probed once)."""
    global _SCALABLE_OK
    if _SCALABLE_OK is None:
        integration = o3d.pipelines.integration
        volume = integration.ScalableTSDFVolume(voxel_length=0.05, sdf_trunc=0.2, color_type=integration.TSDFVolumeColorType.RGB8)
        camera = CameraModel(32)
        volume.integrate(rgbd_image(np.full((32, 32), 2000, np.uint16), None), o3d_intrinsic(camera), np.eye(4))
        _SCALABLE_OK = len(volume.extract_triangle_mesh().vertices) > 0
    return _SCALABLE_OK


def write_ply(path: Path, geometry) -> None:
    """Write a point cloud or triangle mesh as binary PLY, atomically."""
    with atomic_path(path) as tmp:
        if isinstance(geometry, o3d.geometry.TriangleMesh):
            ok = o3d.io.write_triangle_mesh(str(tmp), geometry)
        else:
            ok = o3d.io.write_point_cloud(str(tmp), geometry)
        if not ok:
            raise ExploreNavError(f"{path}: open3d could not write the PLY file")


# -- the command --------------------------------------------------------------------------------
def _write_mesh(frames: Frames, chosen: np.ndarray, voxel_m: float, out: Path, poses: str, files: dict, seconds: dict) -> dict:
    """The TSDF mesh, written as mesh_POSES.ply when it has vertices (added to `files`, its time to `seconds`); its report."""
    t0 = time.perf_counter()
    mesh, backend = tsdf_mesh(frames, chosen, voxel_m)
    seconds["tsdf"] = time.perf_counter() - t0
    if len(mesh.vertices):
        files["mesh"] = f"mesh_{poses}.ply"
        write_ply(out / files["mesh"], mesh)
    return {"vertices": len(mesh.vertices), "triangles": len(mesh.triangles), "backend": backend}


def _maps(frames: Frames, world: World | None, cloud, chosen: np.ndarray, poses: str, voxel_m: float, png: Path) -> dict:
    """The cloud's top-down map, written to `png`, and {"cloud", "occupancy"}: each map's scores against the
    world's true free space (None without the house), over the cells the same kind of map knows from true poses."""
    spec = map_spec(frames, None if world is None else world.house)
    labels = cloud_labels(np.asarray(cloud.points), spec)
    occ_labels = occupancy_labels(frames, chosen, spec)
    write_png(png, topdown_rgb(labels))
    maps: dict = {"cloud": None, "occupancy": None}
    if world is not None:
        truth_free = world.raster(spec).free
        ref_cloud, ref_occ = (labels, occ_labels) if poses == "true" else true_pose_labels(frames, spec, voxel_m)
        maps["cloud"] = map_scores(labels, truth_free, ref_cloud != UNKNOWN, spec.res_m**2)
        maps["occupancy"] = map_scores(occ_labels, truth_free, ref_occ != UNKNOWN, spec.res_m**2)
    return maps


def reconstruct(
    frames_path: str | Path | Frames,
    poses: str = "true",
    out_dir: str | Path = "runs/reconstruct",
    voxel_m: float = 0.05,
    tsdf: bool = False,
    house: str | Path | None = None,
    **posegraph_options,
) -> dict:
    """Cloud, optional mesh and 2D map of one episode from the chosen poses; returns the report written to
    out_dir/reconstruct_POSES.json. `frames_path`: anything load_frames accepts (a frames.npz, a rollout
    folder or its summary.json, an eval episode JSON), or a loaded Frames."""
    if voxel_m <= 0:
        raise ExploreNavError(f"--voxel must be positive, got {voxel_m}")
    frames = frames_path if isinstance(frames_path, Frames) else load_frames(frames_path)
    out = Path(out_dir)
    seconds: dict[str, float] = {}
    t0 = time.perf_counter()
    chosen, pg_report = episode_poses(frames, poses, **posegraph_options)
    seconds["poses"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    cloud, raw_points = frames_cloud(frames.depth_mm, frames.rgb, chosen, frames.camera, voxel_m)
    seconds["cloud"] = time.perf_counter() - t0
    files = {"cloud": f"cloud_{poses}.ply"}
    write_ply(out / files["cloud"], cloud)

    mesh_report = _write_mesh(frames, chosen, voxel_m, out, poses, files, seconds) if tsdf else None

    t0 = time.perf_counter()
    world = find_world(frames, house)
    files["map"] = f"map_{poses}.png"
    maps = _maps(frames, world, cloud, chosen, poses, voxel_m, out / files["map"])
    seconds["maps"] = time.perf_counter() - t0

    report = {
        "house_id": frames.house_id,
        "noise_eta": frames.noise_eta,
        "poses": poses,
        "frames": frames.num_frames,
        "voxel_m": voxel_m,
        "points": raw_points,
        "voxels": len(cloud.points),
        "mesh": mesh_report,
        "map": maps,
        "iou_definition": "over cells known in this map or in the same kind of map from true poses; free and occupied cells vs house_raster().free",
        "files": files,
        "seconds": {k: round(v, 3) for k, v in seconds.items()},
    }
    if world is None:
        report["note"] = f"house {frames.house_id!r} not found: no IoU (pass house=...)"
    if pg_report is not None:
        report["posegraph"] = pg_report
        files["poses"] = "poses_optimized.csv"
        write_text_atomic(out / files["poses"], poses_csv(chosen))
        write_posegraph_json(out / "posegraph.json", pg_report)
    write_json_atomic(out / f"reconstruct_{poses}.json", report)
    return report
