"""The episode's fast paths (issue 12) give the same floats, bit for bit, as the code they replaced.

Each reference below is the previous implementation, copied verbatim (only renamed); the fast path is
compared with it on random inputs, byte for byte (``tobytes``: ``-0.0`` and ``0.0`` differ, NaNs must match).
The golden episode records (tests/test_sim_golden.py) check the same end to end.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bsc_qp.kinematics import DifferentialDrive, Omnidirectional
from bsc_qp.sim.agent import DWAConfig
from bsc_qp.sim.agent.clearance import ArcClearance, visible
from bsc_qp.sim.agent.rollout import ArcRollout
from bsc_qp.sim.agent.route import RouteTracker, waypoints
from bsc_qp.sim.agent.window import DynamicWindow, linspace
from bsc_qp.sim.operators import OperatorParams
from bsc_qp.sim.operators.hands import _clip
from bsc_qp.sim.operators.intent import Intent
from bsc_qp.sim.operators.pursuit import RoutePursuit
from bsc_qp.sim.scenarios import build_layout, load_scenario
from bsc_qp.sim.sensors import LaserScanner
from bsc_qp.sim.world import World
from bsc_qp.types import Pose2D


def same(a: object, b: object) -> bool:
    """Bitwise equality of floats / arrays / tuples of them."""
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    a_arr, b_arr = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a_arr.shape == b_arr.shape and a_arr.tobytes() == b_arr.tobytes()


ROBOTS = [DifferentialDrive.turtlebot2(), DifferentialDrive.jackal(), Omnidirectional(max_linear=1.0, max_angular=2.0,
                                                                                      max_linear_accel=1.0,
                                                                                      max_angular_accel=2.0,
                                                                                      radius=0.3)]


# --------------------------------------------------------------------------- references (previous code)
def ref_samples(win: DynamicWindow, v_prev: float, w_prev: float, goal_dist_m: float | None):
    c = win.config
    robot = win.robot
    v_max, w_max = float(robot.max_linear), float(robot.max_angular)
    dv, dw = robot.max_linear_accel * c.dt, robot.max_angular_accel * c.dt
    v0 = min(max(v_prev, -v_max), v_max)
    w0 = min(max(w_prev, -w_max), w_max)
    v_lo, v_hi = max(0.0, v0 - dv), min(v_max, v0 + dv)
    if v_lo > v_hi:
        v_lo = v_hi
    if goal_dist_m is not None:
        v_stop = math.sqrt(2.0 * robot.max_linear_accel * max(goal_dist_m - 0.5 * c.goal_tolerance_m, 0.0))
        v_hi = max(v_lo, min(v_hi, v_stop))
    w_lo, w_hi = max(-w_max, w0 - dw), min(w_max, w0 + dw)
    vs = np.linspace(v_lo, v_hi, c.samples_v)
    ws = np.linspace(w_lo, w_hi, c.samples_w)
    if w_lo < 0.0 < w_hi:
        ws[np.argmin(np.abs(ws))] = 0.0
    V = np.repeat(vs, c.samples_w)
    W = np.tile(ws, c.samples_v)
    feasible = np.all(win._Gv * V + win._Gw * W <= win._h_vel, axis=0)
    if not feasible.all():
        V, W = V[feasible], W[feasible]
    return V, W


def ref_clearance_points(X: np.ndarray, Y: np.ndarray, near: np.ndarray) -> np.ndarray:
    d2 = (X.reshape(-1, 1) - near[:, 0]) ** 2 + (Y.reshape(-1, 1) - near[:, 1]) ** 2
    return np.sqrt(d2.min(axis=1).reshape(X.shape).min(axis=1))


def ref_visible(p_robot: np.ndarray, pts: np.ndarray, clear_m: float) -> bool:
    if len(pts) == 0:
        return True
    L = math.hypot(p_robot[0], p_robot[1])
    if L < 1e-9:
        return True
    ux, uy = p_robot[0] / L, p_robot[1] / L
    px, py = pts[:, 0], pts[:, 1]
    s = np.clip(px * ux + py * uy, 0.0, L)
    dx = px - s * ux
    dy = py - s * uy
    return bool(np.min(dx * dx + dy * dy) > clear_m * clear_m)


def ref_ranges_numpy(sc: LaserScanner, pose: Pose2D) -> np.ndarray:
    dirs = Pose2D(0.0, 0.0, pose.theta).to_world(sc._dir_robot)
    dx, dy = dirs[:, 0], dirs[:, 1]
    dxc, dyc = dx[:, None], dy[:, None]
    ox, oy = pose.x, pose.y
    best = sc._inf_beams.copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        if sc._n_seg:
            ex, ey = sc._ex, sc._ey
            inv = 1.0 / (dxc * ey - dyc * ex)
            t = (sc._k - ox * ey + oy * ex) * inv
            u = (dyc * (sc._ax - ox) - dxc * (sc._ay - oy)) * inv
            t[(t < 0.0) | (u < 0.0) | (u > 1.0)] = np.inf
            np.minimum(best, t.min(axis=1), out=best)
        cc = sc._circ_c
        cr2 = sc._circ_r2
        if sc.world.people:
            cc = np.vstack((cc, sc.world.people_positions()))
            cr2 = np.concatenate((cr2, sc.world.people_radius_m**2))
        if len(cc):
            mx, my = ox - cc[:, 0], oy - cc[:, 1]
            bq = dxc * mx + dyc * my
            disc = bq * bq - (mx * mx + my * my - cr2)
            t = -bq - np.sqrt(disc)
            t[~(t >= 0.0)] = np.inf
            np.minimum(best, t.min(axis=1), out=best)
    return best


class RefRoute:
    """The previous RouteTracker's advance / remaining / carrot (numpy indexing, no caches)."""

    def __init__(self, config: DWAConfig, sight_m: float) -> None:
        self.config, self.sight_m, self.index = config, sight_m, 0

    def advance(self, pose, wps):
        c = self.config
        i = min(self.index, len(wps) - 1)
        while i < len(wps) - 1:
            ax, ay = wps[i]
            d = math.hypot(ax - pose.x, ay - pose.y)
            passed = (pose.x - ax) * (wps[i + 1, 0] - ax) + (pose.y - ay) * (wps[i + 1, 1] - ay) > 0.0
            if d < c.waypoint_reached_m or (passed and d < c.lookahead_m):
                i += 1
            else:
                break
        self.index = i

    def remaining(self, pose, wps):
        i = self.index
        d = math.hypot(wps[i, 0] - pose.x, wps[i, 1] - pose.y)
        if i < len(wps) - 1:
            seg = np.diff(wps[i:], axis=0)
            d += float(np.sum(np.hypot(seg[:, 0], seg[:, 1])))
        return d

    def carrot(self, pose, wps, pts):
        i = self.index
        best = i
        j = i + 1
        while j < len(wps) and math.hypot(wps[j, 0] - pose.x, wps[j, 1] - pose.y) <= self.config.lookahead_m:
            j += 1
        for k in range(j - 1, i, -1):
            if ref_visible(pose.to_local(wps[k])[0], pts, self.sight_m):
                best = k
                break
        return float(wps[best, 0]), float(wps[best, 1])


class RefPursuit:
    """The previous RoutePursuit.progress / carrot (numpy indexing)."""

    def __init__(self, route, lookahead_m):
        wps = np.asarray(route, dtype=float).reshape(-1, 2)
        self.waypoints, self.lookahead_m, self._seg = wps, lookahead_m, 0
        self._seg_len = np.hypot(*np.diff(wps, axis=0).T) if len(wps) > 1 else np.zeros(0)

    def progress(self, x, y):
        wps = self.waypoints
        if len(wps) == 1:
            return 0, 0.0
        best_i, best_s, best_d = self._seg, 0.0, math.inf
        for i in range(self._seg, min(self._seg + 3, len(wps) - 1)):
            ax, ay = wps[i]
            L = self._seg_len[i]
            if L < 1e-9:
                s, d = 0.0, math.hypot(x - ax, y - ay)
            else:
                ux, uy = (wps[i + 1, 0] - ax) / L, (wps[i + 1, 1] - ay) / L
                s = min(max((x - ax) * ux + (y - ay) * uy, 0.0), L)
                d = math.hypot(x - ax - s * ux, y - ay - s * uy)
            if d < best_d - 1e-9:
                best_i, best_s, best_d = i, s, d
        while best_i < len(wps) - 2 and best_s >= self._seg_len[best_i] - 1e-9:
            best_i, best_s = best_i + 1, 0.0
        self._seg = best_i
        return best_i, best_s

    def carrot(self, i, s):
        wps = self.waypoints
        if len(wps) == 1:
            return float(wps[0, 0]), float(wps[0, 1])
        left = self.lookahead_m
        while i < len(wps) - 1:
            L = self._seg_len[i]
            if s + left <= L or i == len(wps) - 2:
                f = min(s + left, L) / L if L > 1e-9 else 1.0
                a, b = wps[i], wps[i + 1]
                return float(a[0] + f * (b[0] - a[0])), float(a[1] + f * (b[1] - a[1]))
            left -= L - s
            i, s = i + 1, 0.0
        return float(wps[-1, 0]), float(wps[-1, 1])


def ref_avoid(self: Intent, v, w, pts, heading_err, turn_rate, steer_scale, waiting):
    p = self.params
    robot = self.robot
    fin = np.isfinite(pts).all(axis=1)
    ahead = pts[fin & (pts[:, 0] > 0.0)]
    if len(ahead):
        ahead = ahead[np.abs(ahead[:, 1]) < robot.radius + p.slowdown_distance_m]
    if not len(ahead):
        return v, w
    rng_m = np.hypot(ahead[:, 0], ahead[:, 1])
    clear = rng_m - robot.radius
    urgency = np.clip(1.0 - clear / p.slowdown_distance_m, 0.0, 1.0) * ahead[:, 0] / np.maximum(rng_m, 1e-9)
    left = ahead[:, 1] > 0.0
    u_left = float(urgency[left].max()) if left.any() else 0.0
    u_right = float(urgency[~left].max()) if (~left).any() else 0.0
    half_w = robot.radius + 0.05
    corridor = np.abs(ahead[:, 1]) < half_w
    f = 1.0
    front = math.inf
    if corridor.any():
        a = ahead[corridor]
        front = float(np.min(a[:, 0] - np.sqrt(np.maximum(half_w * half_w - a[:, 1] ** 2, 0.0))))
        f = min(1.0, max(0.0, (front - p.stop_distance_m) / (p.slowdown_distance_m - p.stop_distance_m)))
        v *= f
    if f < 0.2:
        if abs(heading_err) > 0.3:
            w = math.copysign(min(turn_rate, (0.3 + 1.5 * abs(heading_err)) * steer_scale), heading_err)
            w = 0.0 if waiting else w
        else:
            side = u_right - u_left
            if abs(side) < 0.05:
                side = heading_err if heading_err != 0.0 else 1.0
            w = math.copysign(0.5 * turn_rate, side)
    else:
        w += p.avoid_gain * turn_rate * (u_right - u_left)
    if front < 0.5 * p.stop_distance_m:
        v = -min(0.15, 0.2 * robot.max_linear)
    return v, w


# --------------------------------------------------------------------------- tests
def test_linspace_is_numpy_linspace_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    cases = [(0.0, 0.0), (1.0, 1.0), (-0.0, 0.0), (0.0, 5e-324), (1e-320, 3e-320), (-3.14, 3.14), (0.7, 0.2)]
    cases += [tuple(rng.normal(0, 2, 2)) for _ in range(300)]
    for a, b in cases:
        for n in (1, 2, 3, 6, 13, 25):
            assert same(np.array(linspace(a, b, n)), np.linspace(a, b, n)), (a, b, n)


@pytest.mark.parametrize("robot", ROBOTS, ids=["turtlebot2", "jackal", "omni"])
def test_window_grid_and_arcs_match_the_previous_samples_and_arcs(robot) -> None:
    rng = np.random.default_rng(1)
    for cfg in (DWAConfig(), DWAConfig(samples_v=4, samples_w=9, horizon_s=2.0)):
        win, ro = DynamicWindow(robot, cfg), ArcRollout(robot, cfg)
        for _ in range(300):
            v_prev = float(rng.uniform(-1.5, 1.5) * robot.max_linear)
            w_prev = float(rng.choice([0.0, 1e-12, -1e-10, rng.uniform(-1.5, 1.5) * robot.max_angular]))
            goal = None if rng.random() < 0.5 else float(rng.uniform(0.0, 2.0))
            V0, W0 = ref_samples(win, v_prev, w_prev, goal)
            vs, ws, iv, iw = win.grid(v_prev, w_prev, goal)
            assert same(win.samples(v_prev, w_prev, goal), (V0, W0))
            assert same((vs[iv], ws[iw]), (V0, W0))
            if len(V0):
                assert same(ro.grid_arcs(vs, ws, iv, iw), ro.arcs(V0, W0))


def test_clearance_and_visibility_match_the_previous_formulas() -> None:
    rng = np.random.default_rng(2)
    robot = DifferentialDrive.jackal()
    cfg = DWAConfig(clearance_method="points")
    win, ro = DynamicWindow(robot, cfg), ArcRollout(robot, cfg)
    arc_clear = ArcClearance(cfg, robot.radius + cfg.margin_m)
    for _ in range(200):
        V, W = win.samples(float(rng.uniform(0, robot.max_linear)), float(rng.uniform(-2, 2)), None)
        X, Y, _ = ro.arcs(V, W)
        pts = rng.uniform(-3.0, 3.0, size=(int(rng.integers(1, 12)), 2))
        assert same(arc_clear(X, Y, pts), arc_clear_ref(arc_clear, X, Y, pts))
        for p in (pts[0], (0.0, 0.0), rng.normal(0, 2, 2), (1e-12, 0.0)):
            assert visible(p, pts, 0.4) == ref_visible(np.asarray(p), pts, 0.4)


def arc_clear_ref(ac: ArcClearance, X, Y, pts):
    """ArcClearance.__call__ with the previous points formula (same box and filtering)."""
    c, safe_m = ac.config, ac.safe_m
    band = safe_m + c.clearance_cap_m + ac._grid_err_m
    x_lo, x_hi = min(float(X.min()), 0.0) - band, max(float(X.max()), 0.0) + band
    y_lo, y_hi = min(float(Y.min()), 0.0) - band, max(float(Y.max()), 0.0) + band
    px, py = pts[:, 0], pts[:, 1]
    near = pts[(px > x_lo) & (px < x_hi) & (py > y_lo) & (py < y_hi)]
    if len(near) == 0:
        return np.full(X.shape[0], safe_m + c.clearance_cap_m + 1.0)
    return ref_clearance_points(X, Y, near)


@pytest.mark.parametrize("name", ["doorway", "construction", "lab"])
def test_scanner_matches_the_previous_ray_cast(name: str) -> None:
    s = load_scenario(name)
    rng = np.random.default_rng(3)
    world = World(build_layout(s, rng), s.robot_model(), s.start)
    sc = LaserScanner(world)
    lo, hi = np.min(world.segments_a, axis=0) - 1.0, np.max(world.segments_a, axis=0) + 1.0
    poses = [s.start, Pose2D(s.start.x, s.start.y, 0.0), Pose2D(s.start.x, s.start.y, math.pi / 2)]
    poses += [Pose2D(float(x), float(y), float(th)) for x, y, th in
              zip(rng.uniform(lo[0], hi[0], 150), rng.uniform(lo[1], hi[1], 150), rng.uniform(-4, 4, 150), strict=True)]
    for k, pose in enumerate(poses):
        if k % 10 == 0:
            world.step(0.05)  # people move
        assert same(sc._ranges_numpy(pose), ref_ranges_numpy(sc, pose)), pose


def test_route_tracker_matches_the_previous_one_along_a_walk() -> None:
    s = load_scenario("construction")
    cfg = DWAConfig()
    sight = 0.5
    goal = (float(s.goal[0]), float(s.goal[1]))
    route = tuple((float(x), float(y)) for x, y in s.route)
    fast, ref = RouteTracker(cfg, sight), RefRoute(cfg, sight)
    rng = np.random.default_rng(4)
    x, y = s.start.x, s.start.y
    wps_ref = waypoints(goal, route)
    for _ in range(400):
        wps = fast.waypoints(goal, route)
        assert same(wps, wps_ref)
        tgt = wps_ref[min(ref.index + 1, len(wps_ref) - 1)]
        x += 0.05 * (tgt[0] - x) + float(rng.normal(0, 0.05))
        y += 0.05 * (tgt[1] - y) + float(rng.normal(0, 0.05))
        pose = Pose2D(x, y, float(rng.uniform(-4, 4)))
        pts = rng.uniform(-2, 2, size=(int(rng.integers(0, 30)), 2))
        fast.advance(pose, wps)
        ref.advance(pose, wps_ref)
        assert fast.index == ref.index
        assert same(fast.remaining(pose, wps), ref.remaining(pose, wps_ref))
        assert same(fast.carrot(pose, wps, pts), ref.carrot(pose, wps_ref, pts))
    # a mutable route is never cached: a changed list gives the new waypoints
    lst = [list(p) for p in route]
    first = fast.waypoints(goal, lst)
    lst[0][0] += 1.0
    assert same(fast.waypoints(goal, lst), waypoints(goal, lst)) and not same(first, waypoints(goal, lst))


def test_pursuit_matches_the_previous_one() -> None:
    rng = np.random.default_rng(5)
    route = [(0.0, 0.0), (2.0, 0.0), (2.0, 0.0), (3.0, 1.5), (3.0, 4.0), (6.0, 4.0)]
    fast, ref = RoutePursuit(route, 1.0), RefPursuit(route, 1.0)
    x = y = 0.0
    for _ in range(500):
        x += float(rng.normal(0.02, 0.05))
        y += float(rng.normal(0.015, 0.05))
        a, b = fast.progress(x, y), ref.progress(x, y)
        assert a[0] == b[0] and same(a[1], b[1])
        assert same(fast.carrot(*a), ref.carrot(*b))
    one = RoutePursuit([(1.0, 2.0)], 1.0)
    assert one.progress(0.0, 0.0) == (0, 0.0) and one.carrot(0, 0.0) == (1.0, 2.0)


def test_joystick_clip_is_numpy_clip() -> None:
    for x in (0.0, -0.0, 0.3, -0.3, 1.0, -1.0, 2.0, -7.5, math.inf, -math.inf, math.nan, 5e-324):
        for lim in (0.5, 1.0):
            assert same(_clip(x, lim), float(np.clip(x, -lim, lim))), (x, lim)


def test_operator_avoidance_matches_the_previous_one() -> None:
    rng = np.random.default_rng(6)
    robot = DifferentialDrive.jackal()
    intent = Intent(OperatorParams(), robot, RoutePursuit([(0.0, 0.0), (5.0, 0.0)], 1.0), 0.5)
    for k in range(600):
        n = int(rng.integers(0, 60))
        pts = rng.uniform(-1.5, 2.0, size=(n, 2))
        if k % 7 == 0 and n:
            pts[rng.integers(0, n)] = (np.inf, 0.3)
        args = (float(rng.uniform(0, 1)), float(rng.uniform(-1, 1)), pts, float(rng.uniform(-1, 1)), 1.5,
                float(rng.uniform(0.3, 1)), bool(rng.random() < 0.3))
        assert same(intent._avoid(*args), ref_avoid(intent, *args))


def test_distance_field_at_cells_is_scipy_edt_bit_for_bit() -> None:
    from scipy import ndimage

    from bsc_qp.sim.agent.clearance import _edt_at

    rng = np.random.default_rng(7)
    for k in range(60):
        ny, nx = int(rng.integers(5, 70)), int(rng.integers(5, 70))
        free = rng.random((ny, nx)) > float(rng.choice([0.01, 0.05, 0.3]))
        free[rng.integers(0, ny), rng.integers(0, nx)] = False
        if k % 5 == 0:  # a ring of cells: many equidistant nearest cells (ties)
            yy, xx = np.mgrid[:ny, :nx]
            free = np.abs(np.hypot(yy - ny / 2, xx - nx / 2) - min(ny, nx) / 3) > 0.5
        res = float(rng.choice([0.05, 0.1, 0.037]))
        iy = rng.integers(0, ny, size=(30, 19))
        ix = rng.integers(0, nx, size=(30, 19))
        assert same(_edt_at(free, res, iy, ix), ndimage.distance_transform_edt(free, sampling=res)[iy, ix])


def ref_cost(self, V, W, X, Y, TH, clear, target, final_target, goal_dist_m, nav_lookup):
    """The previous DWAAgent._cost."""
    c = self.config
    robot = self.robot
    v_max, w_max = float(robot.max_linear), float(robot.max_angular)
    ex, ey = X[:, -1], Y[:, -1]
    dxt, dyt = target[0] - ex, target[1] - ey
    dist_end = np.hypot(dxt, dyt)
    if final_target:
        dist_end = np.sqrt(np.min((X - target[0]) ** 2 + (Y - target[1]) ** 2, axis=1))
    progress = dist_end if nav_lookup is None else nav_lookup(ex, ey)
    err = np.arctan2(dyt, dxt) - TH
    head = np.abs((err + math.pi) % (2.0 * math.pi) - math.pi)
    head *= np.minimum(1.0, dist_end / self._safe_m)
    need = math.atan2(target[1], target[0])
    stop_rot = W * c.dt + W * np.abs(W) / (2.0 * robot.max_angular_accel)
    overshoot = np.maximum(0.0, math.copysign(1.0, need) * stop_rot - abs(need))
    cost = (c.weight_heading / math.pi) * (head + overshoot)
    cost += (c.weight_distance / max(self.rollout.reach_m, 1e-6)) * progress
    margin_left = np.minimum(clear - self._safe_m, c.clearance_cap_m)
    cost += (c.weight_clearance / c.clearance_cap_m) * (c.clearance_cap_m - margin_left)
    speed_scale = min(1.0, goal_dist_m / c.slowdown_m) if final_target else 1.0
    cost += (c.weight_speed * speed_scale / v_max) * (v_max - V)
    if abs(self._last_w) > 0.05 * w_max:
        cost += c.weight_oscillation * (W * self._last_w < 0.0)
    return cost


def test_dwa_cost_matches_the_previous_one() -> None:
    from bsc_qp.sim.agent import DWAAgent

    rng = np.random.default_rng(8)
    agent = DWAAgent(DifferentialDrive.turtlebot2(), DWAConfig())
    for k in range(300):
        vs, ws, iv, iw = agent.window.grid(float(rng.uniform(0, 0.7)), float(rng.uniform(-3, 3)), None)
        V, W = vs[iv], ws[iw]
        X, Y, TH = agent.rollout.grid_arcs(vs, ws, iv, iw)
        clear = rng.uniform(0.0, 1.0, size=len(V))
        target = rng.normal(0, 2, size=2) if k % 9 else np.array([0.0, 0.0])
        agent._last_w = float(rng.choice([0.0, 0.5, -1.0]))
        args = (V, W, X, Y, TH, clear, target, bool(k % 2), float(rng.uniform(0, 3)), None)
        assert same(agent._cost(*args), ref_cost(agent, *args))


def test_planners_share_the_grid_graph_but_not_its_weights() -> None:
    from bsc_qp.sim.agent.navfn import NavigationFunction

    cfg = DWAConfig()
    wall = np.column_stack((np.full(40, 1.0), np.linspace(-2.0, 2.0, 40)))
    pose, target = Pose2D(0.0, 0.0, 0.0), np.array([3.0, 0.0])
    a, b, fresh = NavigationFunction(cfg, 0.25), NavigationFunction(cfg, 0.25), NavigationFunction(cfg, 0.25)
    first = a._plan_field(pose, target, wall)
    b._plan_field(pose, np.array([-2.0, 1.0]), wall[:10])  # other weights in b's copy
    again = a._plan_field(pose, target, wall)
    other = fresh._plan_field(pose, target, wall)
    assert a._graph is not b._graph and a._graph.indices is not b._graph.indices
    for plan in (again, other):
        assert same(plan[1], first[1]) and np.array_equal(plan[2], first[2])
