"""A hand-held camera path: waypoints in the free space, a smooth spline, jitter; held-out poses.

Positions and look angles are interpolated by cubic splines over the path length, so the camera
moves smoothly; small smooth jitter (a few millimetres, a fraction of a degree) makes it look
hand-held. Every sampled position keeps a clearance from walls and furniture, so the camera never
enters an object. Orientation: yaw about the Manhattan z axis (0 = looking along +x), pitch
(negative = looking down) and a small roll; camera axes are OpenCV (x right, y down, z forward).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import distance_transform_edt, minimum_filter1d, uniform_filter1d
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial.transform import Rotation

from mgslam.datasets.synthetic.scene import DoorStop, RoomStop, Scene
from mgslam.errors import DatasetError

CELL_M = 0.05
WAYPOINT_CLEARANCE_M = 0.55
PATH_CLEARANCE_M = 0.3
DOOR_APPROACH_M = (0.5, 1.0)  # straight run-up before and after a door
ROUTE_STEP_M = 0.25
ROUTE_CENTRE_WEIGHT_M = 0.3  # routes prefer cells far from obstacles
CLOSE_TURN_DEG = (50.0, 140.0)  # close views turn this far from one target to the next, if they can
#: Close views keep the floor in view: the ray this far below the optical axis (tangent; 15 degrees,
#: the lowest fifth of the rows at the synthetic camera's 63 x 49 degree field of view) reaches the
#: floor before the first wall or furniture ahead, so a turn never sweeps over a bare wall alone.
FLOOR_RAY_TAN = 0.27
FLOOR_VIEW_SMOOTH_S = 0.3  # the look dips this long before a near wall comes into view
MAX_PITCH_DOWN_DEG = 65.0


class FreeSpace:
    """Clearance (metres to the nearest wall or furniture footprint) on a grid of the floor plan."""

    def __init__(self, scene: Scene) -> None:
        lo = np.min([r.lo_m for r in scene.rooms], axis=0) - 0.5
        hi = np.max([r.hi_m for r in scene.rooms], axis=0) + 0.5
        self.origin = lo
        shape = np.ceil((hi - lo) / CELL_M).astype(int)
        centres = (
            lo
            + (np.stack(np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij"), -1) + 0.5)
            * CELL_M
        )
        free = np.zeros(shape, bool)
        for room in scene.rooms:
            free |= room.contains(centres)
        for door in scene.doors:
            free |= door.contains(scene.rooms, centres)
        for fp in scene.footprints:
            free &= ~np.all((centres >= fp.lo_m) & (centres <= fp.hi_m), axis=-1)
        self.clearance_m = distance_transform_edt(free) * CELL_M
        self._graph = None

    def _cell(self, xy: np.ndarray) -> np.ndarray:
        return np.floor((np.asarray(xy) - self.origin) / CELL_M).astype(int)

    def _routing_graph(self):
        """8-connected graph of the cells with enough clearance; steps cost more near obstacles."""
        if self._graph is None:
            allowed = self.clearance_m >= PATH_CLEARANCE_M + CELL_M
            ids = np.full(allowed.shape, -1)
            ids[allowed] = np.arange(allowed.sum())
            rows, cols, weights = [], [], []
            nx, ny = allowed.shape
            for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
                a = ids[max(0, -dx) : nx - max(0, dx), max(0, -dy) : ny - max(0, dy)]
                b = ids[max(0, dx) : nx - max(0, -dx) or None, max(0, dy) : ny - max(0, -dy) or None]
                ca = self.clearance_m[max(0, -dx) : nx - max(0, dx), max(0, -dy) : ny - max(0, dy)]
                cb = self.clearance_m[
                    max(0, dx) : nx - max(0, -dx) or None, max(0, dy) : ny - max(0, -dy) or None
                ]
                both = (a >= 0) & (b >= 0)
                length = CELL_M * np.hypot(dx, dy)
                rows.append(a[both])
                cols.append(b[both])
                weights.append(length * (1.0 + ROUTE_CENTRE_WEIGHT_M / (0.5 * (ca[both] + cb[both]))))
            n = int(allowed.sum())
            graph = csr_matrix(
                (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), (n, n)
            )
            self._graph = (graph, ids)
        return self._graph

    def route(self, start_xy: np.ndarray, end_xy: np.ndarray) -> np.ndarray | None:
        """A smooth polyline (N×2, every ``ROUTE_STEP_M``) from start to end through the free space,
        kept away from obstacles, or ``None`` when the two are not connected."""
        graph, ids = self._routing_graph()
        (i0, j0), (i1, j1) = self._cell(start_xy), self._cell(end_xy)
        source, target = ids[i0, j0], ids[i1, j1]
        if source < 0 or target < 0:
            return None
        _, predecessors = dijkstra(graph, directed=False, indices=source, return_predecessors=True)
        if target != source and predecessors[target] < 0:
            return None
        chain = [target]
        while chain[-1] != source:
            chain.append(predecessors[chain[-1]])
        cells = np.argwhere(ids >= 0)[np.asarray(chain[::-1])]
        polyline = np.vstack([start_xy, self.origin + (cells[1:-1] + 0.5) * CELL_M, end_xy])
        return _smooth_polyline(polyline)

    def distance_ahead(self, xy: np.ndarray, yaw: np.ndarray, max_m: float = 10.0) -> np.ndarray:
        """Horizontal distance (m) from N×2 points along N headings ``yaw`` (rad) to the first wall or
        furniture footprint, by sphere tracing the clearance map (to within a grid cell)."""
        direction = np.stack([np.cos(yaw), np.sin(yaw)], -1)
        travelled = np.zeros(len(xy))
        for _ in range(64):
            step = self.clearance(xy + travelled[:, None] * direction)
            travelled = np.minimum(travelled + step, max_m)
        return travelled

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        """Clearance at N×2 Manhattan points (0 outside the grid)."""
        idx = np.floor((np.asarray(xy) - self.origin) / CELL_M).astype(int)
        inside = np.all((idx >= 0) & (idx < self.clearance_m.shape), axis=-1)
        idx = np.clip(idx, 0, np.array(self.clearance_m.shape) - 1)
        return np.where(inside, self.clearance_m[idx[..., 0], idx[..., 1]], 0.0)


def _resample(polyline: np.ndarray, step_m: float) -> np.ndarray:
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(polyline, axis=0), axis=1))])
    n = max(2, int(np.ceil(arc[-1] / step_m)) + 1)
    samples = np.linspace(0.0, arc[-1], n)
    return np.stack([np.interp(samples, arc, polyline[:, k]) for k in range(polyline.shape[1])], axis=1)


def _smooth_polyline(polyline: np.ndarray) -> np.ndarray:
    """Moving average over ~0.6 m of a polyline resampled every 0.1 m; ends stay fixed."""
    fine = _resample(polyline, 0.1)
    if len(fine) > 7:
        kernel = np.ones(7) / 7
        padded = np.vstack([np.repeat(fine[:1], 3, 0), fine, np.repeat(fine[-1:], 3, 0)])
        fine = np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(2)], axis=1)
        fine[0], fine[-1] = polyline[0], polyline[-1]
    return _resample(fine, ROUTE_STEP_M)


@dataclass(frozen=True)
class _Waypoint:
    xy: np.ndarray
    height_m: float
    yaw: float
    pitch: float


def _closest_angle(angle: float, reference: float) -> float:
    return reference + (angle - reference + np.pi) % (2 * np.pi) - np.pi


def _room_waypoints(
    scene: Scene, free: FreeSpace, stop: RoomStop, start_xy: np.ndarray | None, rng: np.random.Generator
) -> list[_Waypoint]:
    room = scene.rooms[stop.room]
    lo, hi = np.asarray(room.lo_m), np.asarray(room.hi_m)
    if stop.region_m is not None:
        lo, hi = np.maximum(lo, stop.region_m[0]), np.minimum(hi, stop.region_m[1])
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    theta0 = rng.uniform(0, 2 * np.pi) if start_xy is None else float(np.arctan2(*(start_xy - centre)[::-1]))
    turn = rng.choice([-1.0, 1.0])
    out = []
    for k in range(stop.n):
        for _attempt in range(60):
            theta = theta0 + turn * 2 * np.pi * (k + 0.5) / (stop.n + 0.5) + rng.uniform(-0.3, 0.3)
            xy = centre + rng.uniform(0.15, 0.65) * half * np.array([np.cos(theta), np.sin(theta)])
            if free.clearance(xy[None])[0] >= WAYPOINT_CLEARANCE_M:
                break
        else:
            continue
        if stop.yaw_deg is not None:
            yaw = np.deg2rad(rng.uniform(*stop.yaw_deg))
        elif scene.tour.look == "close":
            previous = out[-1].yaw if out else None
            yaw = _close_yaw(scene, stop.room, xy, previous) + np.deg2rad(rng.uniform(-15, 15))
        else:  # look across the room at the walls
            to_centre = room.centre_m - xy
            yaw = np.arctan2(to_centre[1], to_centre[0]) + np.deg2rad(rng.uniform(-60, 60))
        height = rng.uniform(*scene.tour.height_m)
        out.append(_Waypoint(xy, height, yaw, np.deg2rad(rng.uniform(*scene.tour.pitch_deg))))
    return out


def _close_yaw(scene: Scene, room_id: int, xy: np.ndarray, previous_yaw: float | None) -> float:
    """Yaw of a close view at ``xy``: towards one of the three nearest furniture pieces or room
    corners, the one needing the smallest turn from ``previous_yaw`` within ``CLOSE_TURN_DEG``
    (else the smallest turn; the nearest target when ``previous_yaw`` is None)."""
    room = scene.rooms[room_id]
    lo, hi = np.asarray(room.lo_m), np.asarray(room.hi_m)
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    pieces = [0.5 * (np.asarray(fp.lo_m) + np.asarray(fp.hi_m)) for fp in scene.footprints]
    pieces = [c for c in pieces if room.contains(c[None])[0]]
    candidates = np.vstack([corners, *pieces]) if pieces else corners
    nearest = candidates[np.argsort(np.linalg.norm(candidates - xy, axis=1))[:3]]
    yaws = np.arctan2(nearest[:, 1] - xy[1], nearest[:, 0] - xy[0])
    if previous_yaw is None:
        return float(yaws[0])
    turns = np.abs((yaws - previous_yaw + np.pi) % (2 * np.pi) - np.pi)
    wide = (turns >= np.deg2rad(CLOSE_TURN_DEG[0])) & (turns <= np.deg2rad(CLOSE_TURN_DEG[1]))
    turns = np.where(wide, turns, turns + 2 * np.pi)  # prefer a turn in the range
    return float(yaws[int(np.argmin(turns))])


def _door_waypoints(scene: Scene, stop: DoorStop, rng: np.random.Generator) -> list[_Waypoint]:
    door = scene.doors[stop.door]
    centre = door.centre_xy(scene.rooms)
    direction = np.zeros(2)
    direction[0 if door.axis == "x" else 1] = 1.0 if stop.forward else -1.0
    yaw = float(np.arctan2(direction[1], direction[0]))
    height = float(np.mean(scene.tour.height_m))
    far, near = DOOR_APPROACH_M[1], DOOR_APPROACH_M[0]
    pitch = np.deg2rad(rng.uniform(-15, -5))
    return [_Waypoint(centre + s * direction, height, yaw, pitch) for s in (-far, -near, 0.0, near, far)]


def _waypoints(scene: Scene, free: FreeSpace, rng: np.random.Generator) -> list[_Waypoint]:
    points: list[_Waypoint] = []
    for stop in scene.tour.stops:
        if isinstance(stop, DoorStop):
            points += _door_waypoints(scene, stop, rng)
        else:
            points += _room_waypoints(scene, free, stop, points[-1].xy if points else None, rng)
    return points


def _smooth_noise(rng: np.random.Generator, t_s: np.ndarray, amplitude: float, n_channels: int) -> np.ndarray:
    """Sum of three random sinusoids (0.2..2 Hz) per channel, RMS ≈ ``amplitude``; T×C."""
    freqs = rng.uniform(0.2, 2.0, (3, n_channels))
    phases = rng.uniform(0, 2 * np.pi, (3, n_channels))
    weights = rng.uniform(0.5, 1.0, (3, n_channels))
    weights *= amplitude * np.sqrt(2) / np.linalg.norm(weights, axis=0)
    return np.einsum(
        "kc,tkc->tc", weights, np.sin(2 * np.pi * freqs[None] * t_s[:, None, None] + phases[None])
    )


@dataclass(frozen=True)
class CameraPath:
    """The sampled trajectory.

    Attributes:
        manhattan_from_cam: N×4×4 camera poses in the Manhattan frame.
        timestamps_s: N frame times.
        length_m: length of the positional path.
    """

    manhattan_from_cam: np.ndarray
    timestamps_s: np.ndarray
    length_m: float


def look_rotation(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """N×3×3 ``manhattan_from_cam`` rotations (OpenCV camera axes) of yaw/pitch/roll angles (rad)."""
    forward = np.stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)], -1)
    right0 = np.stack([np.sin(yaw), -np.cos(yaw), np.zeros_like(yaw)], -1)
    down0 = np.cross(forward, right0)
    c, s = np.cos(roll)[:, None], np.sin(roll)[:, None]
    right = c * right0 + s * down0
    down = c * down0 - s * right0
    return np.stack([right, down, forward], axis=-1)


def _spline(knots_s: np.ndarray, values: np.ndarray, closed: bool) -> CubicSpline:
    return CubicSpline(knots_s, values, axis=0, bc_type="periodic" if closed else "natural")


@dataclass(frozen=True)
class _Route:
    """Waypoints joined by routes, parametrised by a "time" tau: path length plus turning."""

    tau_xy: np.ndarray  # R route points' tau
    xy: np.ndarray  # R×2
    tau_waypoints: np.ndarray  # W (+1 when closed)
    height: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    length_m: float


def _join(points: list[_Waypoint], free: FreeSpace, closed: bool, m_per_rad: float) -> _Route | None:
    if closed:
        points = [*points, points[0]]
    yaw = np.array([p.yaw for p in points])
    for i in range(1, len(yaw)):
        yaw[i] = _closest_angle(yaw[i], yaw[i - 1])
    xy, tau_xy, tau_wp = [points[0].xy[None]], [np.zeros(1)], [0.0]
    length = 0.0
    for k in range(len(points) - 1):
        segment = free.route(points[k].xy, points[k + 1].xy)
        if segment is None:
            return None
        seg_len = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(segment, axis=0), axis=1))])
        duration = max(np.hypot(seg_len[-1], m_per_rad * (yaw[k + 1] - yaw[k])), 1e-3)
        fraction = seg_len / seg_len[-1] if seg_len[-1] > 0 else np.linspace(0, 1, len(segment))
        xy.append(segment[1:])
        tau_xy.append(tau_wp[-1] + duration * fraction[1:])
        tau_wp.append(tau_wp[-1] + duration)
        length += seg_len[-1]
    heights = np.array([p.height_m for p in points])
    pitch = np.array([p.pitch for p in points])
    return _Route(np.concatenate(tau_xy), np.vstack(xy), np.asarray(tau_wp), heights, yaw, pitch, length)


def plan_path(
    scene: Scene, n_frames: int, fps: float, rng: np.random.Generator, free: FreeSpace
) -> CameraPath:
    """Plans the tour of ``scene`` and samples ``n_frames`` poses; deterministic given ``rng``.

    Consecutive waypoints are joined by shortest routes through the free space that keep away
    from obstacles; positions follow a cubic spline through the route, height and look angles
    cubic splines through the waypoints.

    Raises:
        DatasetError: when no collision-free path was found (another seed usually works).
    """
    closed = scene.tour.closed
    for _attempt in range(40):
        points = _waypoints(scene, free, rng)
        route = _join(points, free, closed, scene.tour.rotation_m_per_rad) if len(points) >= 2 else None
        if route is None:
            continue
        xy_spline = _spline(route.tau_xy, route.xy, closed)
        total = route.tau_xy[-1]
        dense = xy_spline(np.linspace(0, total, max(200, int(route.length_m / 0.02))))
        if free.clearance(dense).min() >= PATH_CLEARANCE_M:
            break
    else:
        raise DatasetError(
            f"synthetic preset {scene.preset!r}: no collision-free camera path found; try another --seed"
        )
    t_s = np.arange(n_frames) / fps
    progress = _progress(rng, n_frames, closed)
    tau = progress * total
    turns = route.yaw[-1] - route.yaw[0]
    yaw_detrended = route.yaw - turns * route.tau_waypoints / total
    position = np.column_stack([xy_spline(tau), _spline(route.tau_waypoints, route.height, closed)(tau)])
    position += _smooth_noise(rng, t_s, 0.004, 3)
    angles = np.deg2rad(_smooth_noise(rng, t_s, 0.4, 3))
    yaw_s = _spline(route.tau_waypoints, yaw_detrended, closed)(tau) + turns * progress + angles[:, 0]
    pitch_s = _spline(route.tau_waypoints, route.pitch, closed)(tau) + angles[:, 1]
    roll_s = np.deg2rad(_smooth_noise(rng, t_s * 0.2, 2.0, 1)[:, 0]) + angles[:, 2]
    if scene.tour.look == "close":
        pitch_s = _keep_floor_in_view(free, position, yaw_s, pitch_s, fps)
    if scene.tour.tremor_deg > 0:  # hand tremor: 0.8-8 Hz (the 0.2-2 Hz sinusoids, 4x faster)
        tremor = np.deg2rad(_smooth_noise(rng, t_s * 4.0, scene.tour.tremor_deg, 3))
        yaw_s, pitch_s, roll_s = yaw_s + tremor[:, 0], pitch_s + tremor[:, 1], roll_s + tremor[:, 2]
    poses = np.tile(np.eye(4), (n_frames, 1, 1))
    poses[:, :3, :3] = look_rotation(yaw_s, pitch_s, roll_s)
    poses[:, :3, 3] = position
    if free.clearance(position[:, :2]).min() < PATH_CLEARANCE_M - 0.05:
        raise DatasetError(f"synthetic preset {scene.preset!r}: jittered camera path left the free space")
    length = float(np.sum(np.linalg.norm(np.diff(dense, axis=0), axis=1)))
    return CameraPath(poses, t_s, length)


def _keep_floor_in_view(
    free: FreeSpace, position: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, fps: float
) -> np.ndarray:
    """Pitch (rad, negative = down) lowered where needed so that the floor stays in the lowest rows
    of the view (:data:`FLOOR_RAY_TAN`), eased in over :data:`FLOOR_VIEW_SMOOTH_S`."""
    ahead = np.maximum(free.distance_ahead(position[:, :2], yaw), 0.1)
    down = np.arctan2(position[:, 2], ahead) - np.arctan(FLOOR_RAY_TAN)
    bound = -np.clip(down, 0.0, np.deg2rad(MAX_PITCH_DOWN_DEG))
    window = 2 * max(1, round(FLOOR_VIEW_SMOOTH_S * fps)) + 1
    # The mean over a window of the window's minima never exceeds the bound at the centre.
    bound = uniform_filter1d(minimum_filter1d(bound, window, mode="nearest"), window, mode="nearest")
    return np.minimum(pitch, bound)


def _progress(rng: np.random.Generator, n_frames: int, closed: bool) -> np.ndarray:
    """Fraction of the path reached at each frame: 0 → 1, monotonic, with a varying walking speed."""
    t = np.linspace(0.0, 1.0, n_frames)
    speed = 1.0 + 0.3 * _smooth_noise(rng, t * 8.0, 1.0, 1)[:, 0]
    if not closed:  # start and stop gently
        speed *= np.clip(np.minimum(t, 1 - t) / 0.08, 0.25, 1.0)
    travelled = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]))])
    return travelled / travelled[-1]


def heldout_candidates(
    free: FreeSpace,
    trajectory: np.ndarray,
    rng: np.random.Generator,
    n: int,
    offset_m: tuple[float, float] = (0.2, 0.4),
    turn_deg: float = 15.0,
) -> np.ndarray:
    """Up to ``n`` candidate ``manhattan_from_cam`` poses beside the trajectory (N×4×4).

    Each starts from a random trajectory pose (N×4×4 ``trajectory``), steps ``offset_m`` sideways
    or up/down and turns up to ``turn_deg`` about the camera's x and y axes: a new viewpoint of the
    part of the room that pose saw. Candidates keep ``offset_m[0]`` from every trajectory position
    and ``PATH_CLEARANCE_M`` from walls and furniture.
    """
    positions = trajectory[:, :3, 3]
    poses = []
    for _attempt in range(200 * max(n, 1)):
        if len(poses) == n:
            break
        base = trajectory[int(rng.integers(len(trajectory)))]
        direction = rng.normal(size=3) * np.array([1.0, 1.0, 0.4])
        xyz = base[:3, 3] + direction / np.linalg.norm(direction) * rng.uniform(*offset_m)
        if free.clearance(xyz[None, :2])[0] < PATH_CLEARANCE_M:
            continue
        if np.linalg.norm(positions - xyz, axis=1).min() < offset_m[0]:
            continue
        turn = Rotation.from_euler("xy", rng.uniform(-turn_deg, turn_deg, 2), degrees=True).as_matrix()
        pose = np.eye(4)
        pose[:3, :3] = base[:3, :3] @ turn
        pose[:3, 3] = xyz
        poses.append(pose)
    return np.asarray(poses).reshape(-1, 4, 4)
