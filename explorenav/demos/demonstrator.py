"""The oracle demonstrator: human-like exploration demonstrations from the true house layout.

Its demos are the "oracle" source of the demo files; it is not the `oracle` evaluation agent
(explorenav.agents.oracle.OracleAgent, frontier exploration planned on the true layout).
Many demos over a house folder, in worker processes: explorenav.demos.generate.

The paper bootstraps its policy on 693 EmbodiedQA human exploration
trajectories, which no longer exist (SUNCG and its houses were withdrawn).
These are stand-ins: an explorer that is given the TRUE layout
of the house (room polygons, walls, doors, furniture) and tours it roughly the
way the EmbodiedQA workers did.

What it does, per demo:

- It starts at a random collision-free pose of the house's main free region
  (random heading) and usually first looks around (a spin of 9° turns).
- It then tours rooms: the next room is drawn among the unvisited ones with
  probability falling off with geodesic distance (mostly the nearest, now and
  then a farther one). Its goal in a room is the room's most open point.
  Paths come from the project's shared planner (explorenav.planning.geodesic)
  on the true layout with obstacles inflated by 0.25 m (body radius 0.15 m
  plus a margin), so they go through doorways and around furniture.
- It follows the path with the six primitives: forward when roughly facing a
  point ~0.5-1 m ahead on the path, 9° turns otherwise, an occasional strafe
  instead of a turn, occasional backward steps, and "hesitation" (a glance to
  one side and back, a wasted turn). Rooms passed through get a glance now
  and then; on reaching a room's goal it usually spins to look around
  (90°-360°).
- It sometimes bumps: mostly it sees a blocked step coming and strafes, backs
  off or turns, but not always.
- It stops after touring a random number of rooms (3-10 by default, the whole
  house at most), never before 100 steps and never after 1000.

Every demo has its own style (turn tolerance, look-ahead, strafe, glance,
hesitation and bump rates drawn per demo) and its own random stream seeded by
(seed, demo index), so no two demos are alike, and the same (houses, count,
seed) always give the same file, whatever the number of workers.

Motion is simulated with the simulator's own motion model (`explorenav.sim.simulator.move` on a
collision-only body: the Collider and the primitives' MOTION table, no
rendering), so the recorded true poses are bit-identical to what
ExploreNav-v0 produces when the demo is replayed from its start pose
(`explorenav.demos.replay` checks this).

How it differs from human demonstrators:

- It knows the whole floor plan from the first step: it never explores to
  find a door, never enters a dead end by mistake and never gets lost;
  humans in an unseen house do all three. Its room order is "nearest
  unvisited room, with noise", not curiosity or the question asked.
- Its noise is modelled (per-step probabilities), not intentional: no
  pauses (the action space has no no-op), no reading of the scene, no
  backtracking to re-check a room, no goal-directed detours.
- It moves on shortest paths 0.25 m clear of obstacles, so it keeps to the
  middle less than people do in narrow rooms and cuts corners more tightly.
- Its lengths follow the rooms-to-tour rule above, not people's attention
  spans; EmbodiedQA trajectories also ended at the question's target.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from explorenav.constants import AGENT_RADIUS_M
from explorenav.demos.schema import MIN_DEMO_STEPS, Demo, make_demo
from explorenav.errors import ExploreNavError
from explorenav.houses.geometry import DoorMode
from explorenav.houses.raster import room_mask
from explorenav.houses.world import World
from explorenav.mapping.grid import GridSpec
from explorenav.planning.geodesic import distance_field, inflate, max_pool, path_from_field
from explorenav.sim.actions import ACTION_NAMES, Action
from explorenav.sim.collision import Collider
from explorenav.sim.pose import Pose2, wrap_angle
from explorenav.sim.simulator import move

GENERATOR = "explorenav.demos.generate/oracle-v1"  # the generator id in each demo's meta
MAX_DEMO_STEPS = 1000
PLAN_POOL = 2  # plan on the 0.05 m raster max-pooled to 0.1 m
PLAN_INFLATE_M = 0.25  # body radius 0.15 m + 0.1 m margin


# -- motion: the simulator's own step, without the renderer -------------------------------------
class CollisionBody:
    """The Simulator's motion model (explorenav.sim.simulator.move) without its scene, so poses match exactly."""

    def __init__(self, collider: Collider, pose: Pose2):
        self.collider = collider
        self.pose = Pose2(*map(float, pose))

    def step(self, action: Action) -> tuple[bool, tuple[float, float, float]]:
        """As Simulator.step: apply `action`; returns (bump, executed motion)."""
        self.pose, bump, motion = move(self.collider, self.pose, action)
        return bump, motion

    def blocked(self, action: Action) -> bool:
        """Would `action` bump from the current pose?"""
        return move(self.collider, self.pose, action)[1]


# -- per-house planning data ----------------------------------------------------------------------
@dataclass
class HousePlan:
    """What the oracle knows about a house: free space, rooms, room goals and the distance fields to them."""

    path: Path
    world: World  # the house and the door mode it is planned with
    sha256: str
    collider: Collider
    spec: GridSpec  # the planning grid (0.1 m)
    traversable: np.ndarray  # (rows, cols) bool: inflated free space, main region only
    walkable: np.ndarray  # (rows, cols) bool: free space inflated by the body radius only (line-of-sight checks)
    room_of: np.ndarray  # (rows, cols) int: room id of each cell, -1 outside rooms
    goals: dict[int, tuple[float, float]]  # room id -> most open point of the room
    fields: dict[int, np.ndarray]  # room id -> geodesic distance (m) to its goal
    snap: tuple[np.ndarray, np.ndarray]  # nearest traversable cell (row, col) of every cell
    free_cells: np.ndarray  # (N, 2) traversable (row, col)


def plan_house(path: Path, door_mode: DoorMode = "open") -> HousePlan:
    from explorenav.io import file_sha256

    world = World.load(path, door_mode)
    house = world.house
    raster = world.raster()
    occupied, spec = max_pool(~raster.free, raster.spec, PLAN_POOL)
    trav = ~inflate(occupied, spec, PLAN_INFLATE_M)
    walkable = ~inflate(occupied, spec, AGENT_RADIUS_M + 0.02)
    labels, n = ndimage.label(trav)
    if n == 0:
        raise ExploreNavError(f"{path}: no free space wide enough for the agent")
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    trav = labels == int(np.argmax(sizes))
    room_of = np.full(spec.shape, -1, dtype=np.int32)
    for room in house.rooms:
        room_of[room_mask(spec, house.model_copy(update={"rooms": [room]}))] = room.id
    clearance = ndimage.distance_transform_edt(trav)
    goals, fields = {}, {}
    for room in house.rooms:
        cells = trav & (room_of == room.id)
        if not cells.any():
            continue  # a closet the body cannot reach
        r, c = np.unravel_index(int(np.argmax(np.where(cells, clearance, -1.0))), spec.shape)
        goals[room.id] = spec.cell_center(int(r), int(c))
        fields[room.id] = distance_field(trav, spec, goals[room.id])
    _, idx = ndimage.distance_transform_edt(~trav, return_indices=True)
    free_cells = np.argwhere(trav).astype(np.int32)
    collider = Collider(world.collision_boxes(), AGENT_RADIUS_M)
    return HousePlan(path, world, file_sha256(path), collider, spec, trav, walkable, room_of, goals, fields, (idx[0], idx[1]), free_cells)


def _segment_clear(a: np.ndarray, b: np.ndarray, traversable: np.ndarray, spec) -> bool:
    n = max(int(math.ceil(math.hypot(*(b - a)) / (spec.res_m / 2))), 1)
    t = np.linspace(0.0, 1.0, n + 1)
    row, col = spec.world_to_cell(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
    inside = spec.contains(row, col)
    return bool(inside.all() and traversable[row, col].all())


def shortcut(path: np.ndarray, traversable: np.ndarray, spec) -> np.ndarray:
    """Greedy line-of-sight simplification of a waypoint path over `traversable`."""
    out, i = [path[0]], 0
    while i < len(path) - 1:
        j = i + 1
        while j + 1 < len(path) and _segment_clear(path[i], path[j + 1], traversable, spec):
            j += 1
        out.append(path[j])
        i = j
    return np.asarray(out)


def densify(path: np.ndarray, spacing_m: float) -> np.ndarray:
    """Resample a polyline at about `spacing_m` along its length."""
    pts = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(int(math.ceil(math.hypot(*(b - a)) / spacing_m)), 1)
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        pts.append(a + t * (b - a))
    return np.concatenate(pts)


# -- the explorer -----------------------------------------------------------------------------------
@dataclass
class Style:
    """One demonstrator's habits, drawn per demo."""

    turn_tol_deg: float  # forward when the look-ahead point is within this bearing
    lookahead_m: float
    strafe_p: float  # strafe instead of turning when the path point is off to the side
    back_p: float  # a backward step now and then
    hesitate_p: float  # glance to one side and back / a wasted turn
    glance_pass_p: float  # glance when passing through a new room
    spin_p: float  # look around on reaching a room's goal
    bump_p: float  # walk into a blocked step instead of avoiding it
    careless_p: float  # steer at the full look-ahead point even when it is round a corner
    temperature_m: float  # room choice: weight exp(-distance / temperature)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> "Style":
        return cls(
            turn_tol_deg=float(rng.uniform(10.0, 20.0)),
            lookahead_m=float(rng.uniform(0.75, 1.5)),
            strafe_p=float(rng.uniform(0.0, 0.25)),
            back_p=float(rng.uniform(0.0, 0.01)),
            hesitate_p=float(rng.uniform(0.0, 0.03)),
            glance_pass_p=float(rng.uniform(0.1, 0.4)),
            spin_p=float(rng.uniform(0.3, 0.9)),
            bump_p=float(rng.uniform(0.0, 0.3)),
            careless_p=float(rng.uniform(0.0, 0.3)),
            temperature_m=float(rng.uniform(1.5, 5.0)),
        )


class _Done(Exception):
    """The step budget is spent."""


class Explorer:
    def __init__(self, plan: HousePlan, rng: np.random.Generator, max_steps: int, min_steps: int, rooms_range: tuple[int, int]):
        self.plan = plan
        self.rng = rng
        self.style = Style.draw(rng)
        self.max_steps = max_steps
        self.min_steps = min_steps
        lo, hi = rooms_range
        self.rooms_target = min(int(rng.integers(lo, hi + 1)), max(len(plan.goals), 1))
        self.body = CollisionBody(plan.collider, self._start_pose())
        self.poses: list[Pose2] = [self.body.pose]
        self.actions: list[str] = []
        self.visited: set[int] = set()
        self.toured: list[int] = []  # rooms whose goal was reached
        self.bumps = 0
        self.pending_glance = -1  # steps until a glance, -1 none
        self._note_room()

    # -- primitives ----------------------------------------------------------------------------
    def _start_pose(self) -> Pose2:
        plan = self.plan
        for _ in range(1000):
            r, c = plan.free_cells[int(self.rng.integers(len(plan.free_cells)))]
            x, y = plan.spec.cell_center(int(r), int(c))
            x += float(self.rng.uniform(-0.5, 0.5)) * plan.spec.res_m
            y += float(self.rng.uniform(-0.5, 0.5)) * plan.spec.res_m
            if plan.collider.is_free(x, y):
                return Pose2(x, y, float(self.rng.uniform(-math.pi, math.pi)))
        raise ExploreNavError(f"{plan.path}: found no collision-free start pose")

    def act(self, action: Action) -> bool:
        if len(self.actions) >= self.max_steps:
            raise _Done
        bump, _ = self.body.step(action)
        self.bumps += int(bump)
        self.actions.append(ACTION_NAMES[action])
        self.poses.append(self.body.pose)
        self._note_room()
        if self.pending_glance > 0:
            self.pending_glance -= 1
        return bump

    def _cell(self) -> tuple[int, int]:
        row, col = self.plan.spec.world_to_cell(self.body.pose.x_m, self.body.pose.y_m)
        rows, cols = self.plan.spec.shape
        return min(max(int(row), 0), rows - 1), min(max(int(col), 0), cols - 1)

    def _room(self) -> int:
        return int(self.plan.room_of[self._cell()])

    def _note_room(self) -> None:
        room = self._room()
        if room >= 0 and room not in self.visited:
            self.visited.add(room)
            if len(self.actions) > 0 and self.rng.random() < self.style.glance_pass_p:
                self.pending_glance = int(self.rng.integers(1, 4))

    def spin(self, turns: int, left: bool | None = None) -> None:
        if left is None:
            left = bool(self.rng.random() < 0.5)
        for _ in range(turns):
            self.act(Action.TURN_LEFT if left else Action.TURN_RIGHT)

    def glance(self, turns: int) -> None:
        left = bool(self.rng.random() < 0.5)
        self.spin(turns, left)
        self.spin(turns, not left)

    def look_around(self) -> None:
        """A partial (72°-180°) or, half the time, a fuller (180°-360°) spin in 9° turns."""
        self.spin(int(self.rng.integers(8, 21) if self.rng.random() < 0.5 else self.rng.integers(20, 41)))

    # -- path following -------------------------------------------------------------------------
    def _snapped_xy(self) -> tuple[float, float]:
        r, c = self._cell()
        sr, sc = int(self.plan.snap[0][r, c]), int(self.plan.snap[1][r, c])
        if (sr, sc) == (r, c):
            return self.body.pose.x_m, self.body.pose.y_m
        return self.plan.spec.cell_center(sr, sc)

    def path_to(self, field: np.ndarray) -> np.ndarray | None:
        """(N, 2) waypoints 0.1 m apart from the agent to the field's source, or None if unreachable.

        The planner's cell path, with corners cut wherever the straight line stays
        on the inflated free space (people walk straight lines, not grid staircases).
        """
        path = path_from_field(field, self.plan.spec, self._snapped_xy())
        if path is None:
            return None
        return densify(shortcut(np.asarray(path[::-1], dtype=np.float64), self.plan.traversable, self.plan.spec), self.plan.spec.res_m)

    def _avoid(self, bearing: float) -> None:
        """Forward is blocked: sidestep toward the path, back off, or turn."""
        st = self.style
        sides = [Action.STRAFE_LEFT, Action.STRAFE_RIGHT] if bearing >= 0 else [Action.STRAFE_RIGHT, Action.STRAFE_LEFT]
        if self.rng.random() < 0.6:
            for a in sides:
                if not self.body.blocked(a):
                    self.act(a)
                    return
        if self.rng.random() < 0.3 + 3 * st.back_p and not self.body.blocked(Action.BACKWARD):
            self.act(Action.BACKWARD)
            return
        self.spin(int(self.rng.integers(1, 4)), left=bearing >= 0)

    def follow(self, path: np.ndarray, arrive_m: float) -> bool:
        """Walk along `path`; True on arrival within `arrive_m` of its end, False when stuck."""
        st = self.style
        look_n = max(int(round(st.lookahead_m / self.plan.spec.res_m)), 1)
        tol = math.radians(st.turn_tol_deg)
        i, best, stall = 0, len(path), 0
        while True:
            x, y, yaw = self.body.pose
            if math.hypot(path[-1, 0] - x, path[-1, 1] - y) <= arrive_m:
                return True
            window = path[i : i + 30]
            i += int(np.argmin(np.hypot(window[:, 0] - x, window[:, 1] - y)))
            remaining = len(path) - i
            if remaining < best:
                best, stall = remaining, 0
            else:
                stall += 1
                if stall > 30:
                    return False
            if self.pending_glance == 0:
                self.pending_glance = -1
                self.glance(int(self.rng.integers(2, 7)))
                continue
            u = self.rng.random()
            if u < st.hesitate_p:
                if self.rng.random() < 0.5:
                    self.glance(int(self.rng.integers(1, 4)))
                else:
                    self.spin(1)
                continue
            if u < st.hesitate_p + st.back_p and not self.body.blocked(Action.BACKWARD):
                self.act(Action.BACKWARD)
                continue
            j = min(i + look_n, len(path) - 1)
            here = np.array([x, y])
            careful = self.rng.random() >= st.careless_p
            while careful and j > i + 2 and not _segment_clear(here, path[j], self.plan.walkable, self.plan.spec):
                j -= 2  # look no farther than it can walk straight: no cutting of door jambs
            lx, ly = path[j]
            bearing = wrap_angle(math.atan2(ly - y, lx - x) - yaw)
            if abs(bearing) > tol:
                side = Action.STRAFE_LEFT if bearing > 0 else Action.STRAFE_RIGHT
                if math.radians(35) < abs(bearing) < math.radians(125) and self.rng.random() < st.strafe_p and not self.body.blocked(side):
                    self.act(side)
                else:
                    self.act(Action.TURN_LEFT if bearing > 0 else Action.TURN_RIGHT)
                continue
            if self.body.blocked(Action.FORWARD):
                if self.rng.random() < st.bump_p:
                    self.act(Action.FORWARD)  # walks into it, like people do
                self._avoid(bearing)
                continue
            self.act(Action.FORWARD)

    # -- the tour -------------------------------------------------------------------------------
    def _choose_room(self) -> int | None:
        plan = self.plan
        here = self._room()
        r, c = self._cell()
        sr, sc = int(plan.snap[0][r, c]), int(plan.snap[1][r, c])
        rooms = [k for k in plan.goals if k not in self.visited and k != here]
        if not rooms:
            rooms = [k for k in plan.goals if k != here and k != (self.toured[-1] if self.toured else None)]
        if not rooms:
            return None
        d = np.array([plan.fields[k][sr, sc] for k in rooms])
        ok = np.isfinite(d)
        if not ok.any():
            return None
        rooms = [k for k, good in zip(rooms, ok) if good]
        d = d[ok]
        if self.rng.random() < 0.1:
            return rooms[int(self.rng.integers(len(rooms)))]
        w = np.exp(-(d - d.min()) / self.style.temperature_m)
        return rooms[int(self.rng.choice(len(rooms), p=w / w.sum()))]

    def _wander_field(self) -> np.ndarray | None:
        """A field to a random free point at least 1.5 m away (for houses with one reachable room)."""
        plan = self.plan
        here = distance_field(plan.traversable, plan.spec, self._snapped_xy())
        far = np.argwhere(np.isfinite(here) & (here >= 1.5))
        if len(far) == 0:
            return None
        r, c = far[int(self.rng.integers(len(far)))]
        return distance_field(plan.traversable, plan.spec, plan.spec.cell_center(int(r), int(c)))

    def run(self) -> None:
        try:
            if self.rng.random() < 0.7:
                self.look_around()
            failures = 0
            for _ in range(10_000):  # every round walks or fails; the cap only guards against a bug
                if failures >= 20:
                    break
                if len(self.toured) >= self.rooms_target and len(self.actions) >= self.min_steps:
                    return
                room = self._choose_room()
                field = self.plan.fields[room] if room is not None else self._wander_field()
                path = self.path_to(field) if field is not None else None
                if path is None:
                    failures += 1
                    if room is not None:
                        self.visited.add(room)
                    if field is None:
                        self.spin(int(self.rng.integers(5, 20)))  # nowhere to go: look around
                    continue
                arrive_m = float(self.rng.uniform(0.3, 1.0))
                if self.follow(path, arrive_m):
                    if room is not None:
                        self.visited.add(room)
                        self.toured.append(room)
                    if self.rng.random() < self.style.spin_p:
                        self.look_around()
                else:
                    failures += 1
            # Boxed in (should not happen in a generated house): make up the minimum length turning in place.
            while len(self.actions) < self.min_steps:
                self.spin(1)
        except _Done:
            return


def explore(plan: HousePlan, seed: int, index: int, max_steps: int = MAX_DEMO_STEPS, min_steps: int = MIN_DEMO_STEPS, rooms_range: tuple[int, int] = (3, 10)) -> Demo:
    """One oracle demo in a planned house, from its own random stream (seed, index)."""
    rng = np.random.default_rng([seed, index])
    ex = Explorer(plan, rng, max_steps, min_steps, rooms_range)
    ex.run()
    meta = {
        "generator": GENERATOR,
        "seed": seed,
        "index": index,
        "door_mode": plan.world.door_mode,
        "rooms_in_house": len(plan.world.house.rooms),
        "rooms_toured": len(ex.toured),
        "rooms_visited": len(ex.visited),
        "bumps": ex.bumps,
        "style": {k: round(v, 4) for k, v in asdict(ex.style).items()},
    }
    return make_demo(plan.world.house.id, plan.sha256, ex.poses, ex.actions, "oracle", meta)
