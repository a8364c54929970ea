r"""Obstacle deflection: turn a blocked forward command toward the nearest free heading.

A command blended from a delayed operator (and a drifted agent) often points the
robot straight at a wall or a person beside its path. The obstacle barrier then
does its job: it holds the speed toward the obstacle near zero. But nothing turns
the robot, so it stays pressed against the obstacle until the operator, who sees
the scene a visual delay late and whose correction arrives an input latency late,
turns it by hand: 2-4 s of standstill at the paper's latencies (0.5-1.5 s each way),
and often a second one when the late correction overshoots.

:class:`ObstacleDeflection` is the classic remedy of assistive wheelchair and
teleoperation controllers (obstacle-avoidance assistance that keeps the user's
direction of travel where it is free and deflects it to the nearest free
direction where it is not; e.g. the NavChair's vector-field-histogram
assistance, Levine et al. 1999, and the collaborative wheelchair controller of
Carlson & Demiris 2012). Each tick it sweeps the robot's disc (radius + margin)
along straight lines at ``n_headings`` headings :math:`\phi` in
:math:`[-\phi_{max}, \phi_{max}]` of the robot frame and measures the free distance
:math:`f(\phi)` to the first obstacle point. The command's own direction is
:math:`\phi_c = \mathrm{clip}(w\,T, \pm\phi_{max})` (where its turn points the robot
after the look-ahead time T). The command is *held* while it drives forward (v above
``trigger_speed_m_s``) and :math:`f(\phi_c)` is below ``hold_m`` (0.15 m: the barrier
then lets almost nothing through). Once it has been held for ``hold_s`` (0.5 s: an
operator who steers round the obstacle in time is never overridden; one whose
correction is late by the latency is), the reference's yaw rate is replaced by
:math:`w = \mathrm{clip}(\phi^* / T_{turn}, \pm w_{max})`, with :math:`\phi^*` the free
heading nearest :math:`\phi_c` (one with :math:`f \ge d = \max(d_{min}, v\,T)`, the travel
the command asks for); the forward speed is left as it is (the barrier slows it while
the robot still faces the obstacle). The deflection ends as soon as the command's own
direction offers that travel again. Its side is kept while it lasts unless the other
side is nearer by more than ``side_hysteresis_rad``, so a symmetric obstacle does not
make it chatter. When no heading is free, or the command is slow, stopping or
reversing, the reference passes unchanged.

The deflection only reshapes the reference the QP tracks; the barrier, the limits
and the nonholonomic constraint still bound the command, so it cannot make the
robot less safe than the QP alone. It uses only the obstacle points in the robot
frame, so odometry drift does not affect it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ._checks import nonnegative, positive
from .exceptions import ConfigurationError
from .types import Twist

__all__ = ["ObstacleDeflection", "free_distances"]


def free_distances(points: np.ndarray, headings: np.ndarray, radius_m: float, max_range_m: float) -> np.ndarray:
    """Free travel distance [m] of a disc swept from the origin along each heading.

    Args:
        points: Obstacle points (N, 2) [m] in the robot frame.
        headings: Directions (K,) [rad] in the robot frame (0 = straight ahead).
        radius_m: Disc radius [m] (robot radius plus margin).
        max_range_m: Distances are capped here [m] (also the answer with no point in the way).

    Returns:
        (K,) distances in [0, max_range_m]: how far the disc's centre can move along each
        heading before the disc touches a point; 0 when a point already lies inside the disc
        ahead of its centre.
    """
    out = np.full(headings.shape, float(max_range_m))
    if len(points) == 0:
        return out
    ux, uy = np.cos(headings), np.sin(headings)
    px, py = points[:, 0:1], points[:, 1:2]
    along = px * ux + py * uy  # (N, K)
    cross = px * uy - py * ux
    r2 = radius_m * radius_m
    blocks = (along > 0.0) & (cross * cross < r2)
    if not blocks.any():
        return out
    dist = np.where(blocks, along - np.sqrt(np.maximum(r2 - cross * cross, 0.0)), np.inf)
    return np.clip(dist.min(axis=0), 0.0, max_range_m)


class ObstacleDeflection:
    r"""Reference shaping that turns a held forward command toward the nearest free heading.

    See the module docstring for the rule. Use it with
    ``BlendedQPController(robot, deflection=ObstacleDeflection())``; on its own,
    :meth:`shape` maps (reference, obstacle points, dt) to the shaped reference.

    Args:
        lookahead_s: T: the command's direction is where its turn points after T, and a free heading
            must offer :math:`\max(d_{min}, v\,T)` of travel [s].
        min_free_m: d_min: free travel a heading must offer at least [m].
        hold_m: The command counts as *held* while its own direction has less free travel than this [m]
            (the barrier then lets almost nothing through: at the default decay rate of a Jackal,
            1.8 1/s, at most ~0.2 m/s).
        hold_s: A deflection starts only after the command has been held this long [s]: an operator
            who steers round the obstacle in time is never overridden; one whose correction is late
            by the latency is.
        turn_time_s: T_turn: a deflection turns the robot to the free heading in about this time [s].
        trigger_speed_m_s: Commands slower than this (or reversing) are never deflected [m/s].
        max_offset_rad: phi_max: headings searched on each side of straight ahead [rad] (<= pi).
        n_headings: Headings searched (odd, so straight ahead is one of them).
        margin_m: Added to the robot's radius for the sweep [m] (the barrier's default safety distance).
        side_hysteresis_rad: A deflection switches side only for a heading nearer by more than this [rad].
    """

    def __init__(
        self,
        *,
        lookahead_s: float = 1.0,
        min_free_m: float = 0.3,
        hold_m: float = 0.15,
        hold_s: float = 0.5,
        turn_time_s: float = 0.5,
        trigger_speed_m_s: float = 0.1,
        max_offset_rad: float = math.pi / 2,
        n_headings: int = 37,
        margin_m: float = 0.05,
        side_hysteresis_rad: float = 0.3,
    ) -> None:
        self.lookahead_s = positive("lookahead_s", lookahead_s)
        self.min_free_m = positive("min_free_m", min_free_m)
        self.hold_m = positive("hold_m", hold_m)
        if self.hold_m > self.min_free_m:
            raise ConfigurationError("hold_m", hold_m, f"must be <= min_free_m ({min_free_m!r})")
        self.hold_s = nonnegative("hold_s", hold_s)
        self.turn_time_s = positive("turn_time_s", turn_time_s)
        self.trigger_speed_m_s = nonnegative("trigger_speed_m_s", trigger_speed_m_s)
        self.max_offset_rad = positive("max_offset_rad", max_offset_rad)
        if self.max_offset_rad > math.pi:
            raise ConfigurationError("max_offset_rad", max_offset_rad, "must be <= pi")
        if isinstance(n_headings, bool) or not isinstance(n_headings, (int, np.integer)) or n_headings < 3 \
                or n_headings % 2 == 0:
            raise ConfigurationError("n_headings", n_headings, "must be an odd int >= 3")
        self.n_headings = int(n_headings)
        self.margin_m = nonnegative("margin_m", margin_m)
        self.side_hysteresis_rad = nonnegative("side_hysteresis_rad", side_hysteresis_rad)
        self.headings = np.linspace(-self.max_offset_rad, self.max_offset_rad, self.n_headings)
        self.reset()

    def reset(self) -> None:
        """Forget the state: not held, no deflection in progress."""
        self.held_s = 0.0
        self.active = False
        self.side = 0  # +1 left, -1 right, 0 none

    def state(self) -> dict[str, Any]:
        """The state as a dict (``held_s``, ``active``, ``side``)."""
        return {"held_s": self.held_s, "active": self.active, "side": self.side}

    def restore(self, state: dict[str, Any]) -> None:
        """Put back a state taken with :meth:`state`."""
        self.held_s, self.active, self.side = float(state["held_s"]), bool(state["active"]), int(state["side"])

    def shape(self, reference: Twist, points: np.ndarray, radius_m: float, max_angular_rad_s: float,
              dt: float) -> tuple[Twist, dict[str, Any]]:
        """The shaped reference and a report (``active``; with a forward command also ``free_m``,
        ``needed_m``, ``held_s``; while deflecting ``heading_rad``).

        Args:
            reference: The blended reference [m/s, rad/s].
            points: Obstacle points (N, 2) [m], robot frame (checked finite by the controller).
            radius_m: The robot's radius [m] (the margin is added).
            max_angular_rad_s: The robot's yaw-rate limit [rad/s].
            dt: Time since the previous call [s] (the control period).
        """
        report: dict[str, Any] = {"active": False}
        v = reference.v
        if not v > self.trigger_speed_m_s or len(points) == 0:
            self.reset()
            return reference, report
        need = max(self.min_free_m, v * self.lookahead_s)
        r = radius_m + self.margin_m
        near = points[np.einsum("ij,ij->i", points, points) < (need + r) ** 2]
        phi_c = min(self.max_offset_rad, max(-self.max_offset_rad, reference.w * self.lookahead_s))
        own = float(free_distances(near, np.array([phi_c]), r, need)[0])
        if self.active and own >= need:  # the command's own way is open again: hand it back
            self.reset()
        elif not self.active:
            self.held_s = self.held_s + dt if own < self.hold_m else 0.0
            self.active = self.held_s >= self.hold_s and self.held_s > 0.0
        report.update(free_m=own, needed_m=need, held_s=self.held_s)
        if not self.active:
            return reference, report
        free = free_distances(near, self.headings, r, need)
        ok = free >= need
        if not ok.any():  # boxed in: nothing to turn to, the barrier holds the robot
            return reference, report
        cost = np.abs(self.headings - phi_c)
        if self.side != 0:  # keep the side of the deflection in progress unless the other is much nearer
            other = np.sign(self.headings - phi_c) == -self.side
            cost = cost + np.where(other, self.side_hysteresis_rad, 0.0)
        k = int(np.argmin(np.where(ok, cost, np.inf)))
        phi = float(self.headings[k])
        self.side = 1 if phi > phi_c else -1
        w = min(max_angular_rad_s, max(-max_angular_rad_s, phi / self.turn_time_s))
        report.update(active=True, heading_rad=phi)
        return Twist(v, w, reference.vy), report
