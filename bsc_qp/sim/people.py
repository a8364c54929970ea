"""Walking people: seeded loops at walking speed, polite toward the robot.

Each person walks a closed waypoint loop (a two-point loop paces back and
forth) at a constant speed (1.0-1.4 m/s, sampled from the seed by
:func:`bsc_qp.sim.scenarios.build_layout`), starting at a seeded offset along
the loop. A person **waits** while the robot stands in their way (inside a
corridor one body-plus-robot (+5 cm) wide ahead of them, closer than ``yield_gap_m``
surface to surface), as people do around a robot; so a person never walks into
a robot that stays still, and contacts with people are the robot's doing.
After waiting ``turn_back_s`` a person turns round and walks their loop the
other way (so a robot and a person facing each other never deadlock).

The person only computes where to be; :class:`bsc_qp.sim.world.World` moves
a kinematic pymunk body there each physics step, so contacts stay real.
"""

from __future__ import annotations

import bisect
import math

from .scenarios import PersonRoute

__all__ = ["WalkingPerson"]


class WalkingPerson:
    """One walking person following a waypoint loop (map frame).

    Args:
        route: The placed route (waypoints [m], speed [m/s], radius [m], start offset [m]).
        yield_gap_m: Wait while the robot is ahead closer than this, surface to surface [m].
        turn_back_s: After waiting this long, turn round [s].
    """

    def __init__(self, route: PersonRoute, yield_gap_m: float = 0.6, turn_back_s: float = 1.5) -> None:
        self.turn_back_s = turn_back_s
        self.direction = 1.0  # +1: along the loop, -1: reversed
        self._waited_s = 0.0
        self.route = route
        self.radius_m = route.radius_m
        self.speed_m_s = route.speed_m_s
        self.yield_gap_m = yield_gap_m
        pts = [(float(x), float(y)) for x, y in route.waypoints]
        self._loop = pts + pts[:1]
        self._seg_len = [math.hypot(q[0] - p[0], q[1] - p[1]) for p, q in zip(self._loop[:-1], self._loop[1:],
                                                                                  strict=True)]
        self._cum = [0.0]
        for seg in self._seg_len:
            self._cum.append(self._cum[-1] + seg)
        self.length_m = self._cum[-1]
        self.s_m = route.phase_m % self.length_m if self.length_m > 0 else 0.0
        self.waiting = False

    def _segment(self, s: float) -> int:
        i = bisect.bisect_right(self._cum, s) - 1
        return min(max(i, 0), len(self._seg_len) - 1)

    def position_at(self, s_m: float) -> tuple[float, float]:
        """Point [m] at arc length ``s_m`` along the loop."""
        if self.length_m <= 0.0:
            return self._loop[0]
        s = s_m % self.length_m
        i = self._segment(s)
        f = (s - self._cum[i]) / self._seg_len[i] if self._seg_len[i] > 0 else 0.0
        p, q = self._loop[i], self._loop[i + 1]
        return p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])

    @property
    def position(self) -> tuple[float, float]:
        """Current position [m]."""
        return self.position_at(self.s_m)

    def heading(self) -> tuple[float, float]:
        """Unit walking direction (current loop segment, current walking direction)."""
        if self.length_m <= 0.0:
            return (1.0, 0.0)
        s = self.s_m % self.length_m
        if self.direction < 0.0:
            s = (s - 1e-9) % self.length_m  # at a vertex, walking back means the previous segment
        i = self._segment(s)
        p, q = self._loop[i], self._loop[i + 1]
        n = self._seg_len[i] * self.direction
        return ((q[0] - p[0]) / n, (q[1] - p[1]) / n) if n != 0 else (1.0, 0.0)

    def advance(self, dt: float, robot_xy: tuple[float, float], robot_radius_m: float) -> tuple[float, float]:
        """Walk for ``dt`` seconds unless the robot is in the way; returns the new target position [m]."""
        x, y = self.position
        hx, hy = self.heading()
        rx, ry = robot_xy[0] - x, robot_xy[1] - y
        ahead = rx * hx + ry * hy
        lateral = abs(-rx * hy + ry * hx)
        reach = self.radius_m + robot_radius_m
        self.waiting = bool(ahead > 0.0 and lateral < reach + 0.05 and ahead < reach + self.yield_gap_m)
        if self.waiting:
            self._waited_s += dt
            if self._waited_s >= self.turn_back_s:
                self.direction = -self.direction
                self._waited_s = 0.0
        else:
            self._waited_s = 0.0
            if self.length_m > 0:
                self.s_m = (self.s_m + self.direction * self.speed_m_s * dt) % self.length_m
        return self.position
