"""A house as a pybullet scene, rendered with the CPU TinyRenderer (DIRECT mode).

Boxes of one colour are merged into one mesh: TinyRenderer's cost grows with
shapes and triangles, and a house then needs a few dozen shapes instead of
hundreds. Hidden faces (box bottoms, wall tops under the ceiling) are never
emitted.
"""

from __future__ import annotations

import math

import numpy as np
from explorenav.sim.quiet_pybullet import pb

from explorenav.camera import CameraModel
from explorenav.constants import DEPTH_CLIP_M
from explorenav.houses.geometry import Boxes, wall_frame, wall_pieces
from explorenav.houses.schema import House
from explorenav.houses.world import World

NEAR_M = 0.02
FAR_M = 30.0  # RGB shows the whole room; depth is clipped separately
CEILING_RGB = (0.93, 0.93, 0.9)


def _box_faces(cx, cy, hx, hy, yaw, z0, z1):
    """Vertices (4 per face) and outward normals of a box's side faces and top (the bottom is never seen)."""
    c, s = math.cos(yaw), math.sin(yaw)
    ax, ay = np.array([c, s]) * hx, np.array([-s, c]) * hy
    ctr = np.array([cx, cy])
    corners = [ctr - ax - ay, ctr + ax - ay, ctr + ax + ay, ctr - ax + ay]  # counter-clockwise
    verts, normals = [], []
    for i in range(4):
        a, b = corners[i], corners[(i + 1) % 4]
        n = np.array([b[1] - a[1], -(b[0] - a[0])])
        n = n / (np.linalg.norm(n) + 1e-12)
        verts += [(a[0], a[1], z0), (b[0], b[1], z0), (b[0], b[1], z1), (a[0], a[1], z1)]
        normals += [(n[0], n[1], 0.0)] * 4
    verts += [(p[0], p[1], z1) for p in corners]
    normals += [(0.0, 0.0, 1.0)] * 4
    return verts, normals


def _quad(p_a, p_b, z0, z1, normal_xy):
    """A vertical quad from p_a to p_b facing `normal_xy`, wound counter-clockwise as seen from that side.

    TinyRenderer culls back faces, so winding decides visibility.
    """
    d = np.asarray(p_b) - np.asarray(p_a)
    if d[0] * normal_xy[1] - d[1] * normal_xy[0] > 0:  # d must be the normal turned 90 deg counter-clockwise
        p_a, p_b = p_b, p_a
    verts = [(p_a[0], p_a[1], z0), (p_b[0], p_b[1], z0), (p_b[0], p_b[1], z1), (p_a[0], p_a[1], z1)]
    return verts, [(float(normal_xy[0]), float(normal_xy[1]), 0.0)] * 4


def _wall_faces(house: House):
    """(rgb, verts, normals) for the visible faces of walls: each room-facing side and the jambs of openings.

    The inside of a wall and its outside face are never seen from within the house, so they are not drawn.
    """
    room_rgb = {r.id: r.wall_rgb for r in house.rooms}
    t, h = house.wall_thickness_m, house.wall_height_m
    for wall, a, b in wall_pieces(house):
        p0, d, length, _ = wall_frame(wall)
        n = np.array([-d[1], d[0]])
        for side, rid in ((1.0, wall.rooms[0]), (-1.0, wall.rooms[1])):
            if rid >= 0:
                off = n * side * t / 2
                yield (room_rgb[rid], *_quad(p0 + d * a + off, p0 + d * b + off, 0.0, h, n * side))
        jamb_rgb = room_rgb[max(wall.rooms)]
        for s_m, sign, is_jamb in ((a, -1.0, a > -t / 2 + 1e-6), (b, 1.0, b < length + t / 2 - 1e-6)):
            if is_jamb:
                c = p0 + d * s_m
                yield (jamb_rgb, *_quad(c - n * t / 2, c + n * t / 2, 0.0, h, d * sign))


def _quad_indices(n_quads: int) -> list[int]:
    idx = []
    for q in range(n_quads):
        b = 4 * q
        idx += [b, b + 1, b + 2, b, b + 2, b + 3]
    return idx


class Scene:
    """Owns one pybullet DIRECT client holding one world (a house, its doors drawn as its door mode says)."""

    def __init__(self, world: World, camera: CameraModel):
        self.camera = camera
        self.client = pb.connect(pb.DIRECT)
        self._proj = pb.computeProjectionMatrixFOV(camera.fov_deg, 1.0, NEAR_M, FAR_M, physicsClientId=self.client)
        self._build(world)

    def _add_mesh(self, verts, normals, rgb) -> None:
        idx = _quad_indices(len(verts) // 4)
        vs = pb.createVisualShape(
            pb.GEOM_MESH,
            vertices=[list(map(float, v)) for v in verts],
            indices=idx,
            normals=[list(map(float, v)) for v in normals],
            rgbaColor=[*map(float, rgb), 1.0],
            physicsClientId=self.client,
        )
        pb.createMultiBody(0, -1, vs, physicsClientId=self.client)

    def _build(self, world: World) -> None:
        house = world.house
        groups: dict[tuple, tuple[list, list]] = {}

        def add(rgb, verts, normals):
            g = groups.setdefault(tuple(round(float(c), 3) for c in rgb), ([], []))
            g[0].extend(verts)
            g[1].extend(normals)

        for rgb, verts, normals in _wall_faces(house):
            add(rgb, verts, normals)
        objects: Boxes = world.object_boxes()
        for i in range(len(objects)):
            v, n = _box_faces(*objects.center_xy[i], *objects.half_xy[i], objects.yaw_rad[i], objects.z_min_m[i], objects.z_max_m[i])
            add(objects.rgb[i], v, n)
        h = house.wall_height_m
        for room in house.rooms:
            if len(room.polygon) != 4:
                raise ValueError(f"room {room.id}: only rectangular rooms are rendered")
            add(room.floor_rgb, [(x, y, 0.0) for x, y in room.polygon], [(0.0, 0.0, 1.0)] * 4)
            add(CEILING_RGB, [(x, y, h) for x, y in reversed(room.polygon)], [(0.0, 0.0, -1.0)] * 4)
        for rgb, (v, n) in groups.items():
            self._add_mesh(v, n, rgb)

    def render(self, x_m: float, y_m: float, yaw_rad: float) -> tuple[np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8 and z-depth (H, W) float32 in metres, clipped at 3 m, from one render call."""
        h = self.camera.height_m
        eye = [x_m, y_m, h]
        target = [x_m + math.cos(yaw_rad), y_m + math.sin(yaw_rad), h]
        view = pb.computeViewMatrix(eye, target, [0.0, 0.0, 1.0], physicsClientId=self.client)
        size = self.camera.size_px
        _, _, rgba, zbuf, _ = pb.getCameraImage(
            size,
            size,
            view,
            self._proj,
            renderer=pb.ER_TINY_RENDERER,
            flags=pb.ER_NO_SEGMENTATION_MASK,
            lightDirection=[0.4, 0.3, 1.0],
            lightAmbientCoeff=0.65,
            lightDiffuseCoeff=0.35,
            lightSpecularCoeff=0.0,
            physicsClientId=self.client,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(size, size, 4)[..., :3]
        z = np.asarray(zbuf, dtype=np.float32).reshape(size, size)
        depth = FAR_M * NEAR_M / (FAR_M - (FAR_M - NEAR_M) * z)
        return np.ascontiguousarray(rgb), np.minimum(depth, DEPTH_CLIP_M).astype(np.float32)

    def close(self) -> None:
        if self.client >= 0:
            try:
                pb.disconnect(physicsClientId=self.client)
            except pb.error:
                pass
            self.client = -1

    def __del__(self):
        # At interpreter exit pybullet's module attributes may already be gone (pb.error is None);
        # the server dies with the process then, so there is nothing left to close.
        if getattr(pb, "error", None) is not None:
            self.close()
