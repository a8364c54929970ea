r"""Online estimation and compensation of odometry heading drift (gyro bias) from scan-vs-motion agreement.

A robot that dead-reckons with a biased gyro believes it turned by the true
rotation plus ``b * dt``; its laser, looking at the static world, sees the true
rotation. So over an interval ``[t1, t2]``

.. math:: z = \Delta\theta_{odom} - \Delta\theta_{scan} = e(t_2) - e(t_1) \approx b\,(t_2 - t_1),

where ``e = theta_odom - theta_true`` is the accumulated heading error. This is
the systematic error that dominates dead-reckoning position error (Borenstein &
Feng 1996, "Measurement and correction of systematic odometry errors in mobile
robots", IEEE T-RA 12(6)), and the rotation between two scans is what a scan
matcher recovers best (Censi 2008, "An ICP variant using a point-to-line
metric", ICRA).

Pieces (numpy only):

* :class:`ScanMatcher` - a small 2-D point-to-line ICP (Censi 2008) with
  brute-force nearest neighbours, a shrinking association gate and Cauchy
  weights (so walking people and newly seen surfaces do not pull it), a weak
  prior on translation (a corridor leaves the translation along it
  unobservable; the rotation is still measured), and a covariance from the
  Gauss-Newton information matrix. It says when it is not confident
  (:class:`ScanMatch` ``ok`` / ``reason``).
* :class:`HeadingDriftEstimator` - a Kalman filter on ``[e, b, e_ref]``
  (heading error [rad], bias [rad/s] as a random walk, and a clone of ``e`` at
  the reference scan: stochastic cloning, Roumeliotis & Burdick 2002), fed by
  one scan match every ``0.1-0.5 s`` (short while the bias is uncertain, so the
  odometry's initial guess stays inside the matcher's basin; long once it is
  known, so the signal ``b * dt`` is well above the matcher's precision), plus
  its own drift-corrected dead reckoning (:meth:`HeadingDriftEstimator.correct`).

Bad input (NaN, wrong shape, too few points, a scene without rotation
information such as nothing in range or one small post) gives no update and a
flag in :class:`DriftUpdate`; the outputs are never NaN and :meth:`update`
does not raise on per-tick data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ._checks import nonnegative, positive, real
from .exceptions import ConfigurationError
from .types import Pose2D, wrap_angle

__all__ = [
    "MatcherConfig",
    "PreparedScan",
    "ScanMatch",
    "ScanMatcher",
    "DriftEstimatorConfig",
    "DriftUpdate",
    "ODOMETRY_MODELS",
    "HeadingDriftEstimator",
]


# ---------------------------------------------------------------------------------------------- scan matching
@dataclass(frozen=True)
class MatcherConfig:
    """Settings of :class:`ScanMatcher`.

    Attributes:
        min_points: Fewest usable points (each scan, and matched inliers) for a match.
        max_points: More points than this are thinned evenly (bounds the cost) [-].
        min_range_m: Points closer than this to the sensor are dropped [m].
        normal_radius_m: Neighbours within this radius fit a point's local line [m].
        normal_neighbours: Neighbours (with the point) in the local line fit.
        max_line_flatness: Largest ratio of the fit's small to large eigenvalue for a valid line.
        gate_initial_m: Association gate of the first ICP iteration [m].
        gate_final_m: The gate shrinks geometrically to this [m].
        gate_decay: Factor per iteration.
        cauchy_scale_m: Scale of the Cauchy weight on point-to-line residuals [m].
        range_noise_m: Assumed point noise (the covariance scale floor) [m].
        translation_prior_m: Std of the weak prior on translation around the guess [m].
        min_information: A translation direction whose information is below this fraction of the other
            one's (the length of a corridor) gets no ICP step: it keeps the guess [-].
        max_iterations: ICP iterations at most.
        tolerance_rad: Converged when the rotation step is below this [rad] ...
        tolerance_m: ... and the translation step below this [m].
        min_inlier_fraction: Fewest inliers as a fraction of the current scan's points.
        max_rms_m: Largest RMS point-to-line residual of the inliers for a confident match [m].
        max_rotation_std_rad: Largest rotation std for a confident match [rad].
    """

    min_points: int = 20
    max_points: int = 240
    min_range_m: float = 0.05
    normal_radius_m: float = 0.75
    normal_neighbours: int = 5
    max_line_flatness: float = 0.05
    gate_initial_m: float = 0.6
    gate_final_m: float = 0.15
    gate_decay: float = 0.5
    cauchy_scale_m: float = 0.03
    range_noise_m: float = 0.01
    translation_prior_m: float = 0.3
    min_information: float = 0.01
    max_iterations: int = 20
    tolerance_rad: float = 1e-4
    tolerance_m: float = 1e-3
    min_inlier_fraction: float = 0.3
    max_rms_m: float = 0.05
    max_rotation_std_rad: float = 0.01

    def __post_init__(self) -> None:
        for name in ("min_points", "max_points", "normal_neighbours", "max_iterations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 3:
                raise ConfigurationError(name, v, "must be an integer >= 3")
        if self.max_points < self.min_points:
            raise ConfigurationError("max_points", self.max_points, f"must be >= min_points={self.min_points}")
        nonnegative("min_range_m", self.min_range_m)
        for name in ("normal_radius_m", "max_line_flatness", "gate_initial_m", "gate_final_m", "gate_decay",
                     "cauchy_scale_m", "range_noise_m", "translation_prior_m", "min_information", "tolerance_rad",
                     "tolerance_m", "max_rms_m", "max_rotation_std_rad"):
            positive(name, getattr(self, name))
        if self.gate_decay > 1.0:
            raise ConfigurationError("gate_decay", self.gate_decay, "must be in (0, 1]")
        if not 0.0 <= nonnegative("min_inlier_fraction", self.min_inlier_fraction) <= 1.0:
            raise ConfigurationError("min_inlier_fraction", self.min_inlier_fraction, "must be in [0, 1]")


@dataclass(frozen=True, eq=False)
class PreparedScan:
    """A reference scan ready to be matched against: the points on a local line and the lines' normals.

    Attributes:
        points: (N, 2) points in the scan's robot frame [m] (only those with a valid normal).
        normals: (N, 2) unit normals of the local line through each point.
        offsets: (N,) ``normal . point`` (the line's offset) [m].
        sq_norms: (N,) squared norms of the points [m^2].
    """

    points: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    sq_norms: np.ndarray


@dataclass(frozen=True)
class ScanMatch:
    """Result of one :meth:`ScanMatcher.match`.

    The pose ``(x_m, y_m, rotation_rad)`` is the current scan's robot frame expressed in the
    reference scan's robot frame: ``p_ref = R(rotation_rad) p_cur + (x_m, y_m)``.

    Attributes:
        ok: The match is confident (converged, enough inliers, small residual, small rotation std).
        reason: ``"ok"`` or why not (``"too_few_points"``, ``"few_inliers"``, ``"not_converged"``,
            ``"large_residual"``, ``"rotation_unobservable"``, ``"singular"``).
        rotation_rad: Rotation of the current frame relative to the reference [rad].
        x_m: Translation, reference frame [m].
        y_m: Translation, reference frame [m].
        rotation_std_rad: One-sigma rotation uncertainty [rad] (``inf`` when unknown).
        inliers: Associated points that carried weight.
        rms_m: RMS point-to-line residual of the inliers [m].
        iterations: ICP iterations run.
    """

    ok: bool
    reason: str
    rotation_rad: float = 0.0
    x_m: float = 0.0
    y_m: float = 0.0
    rotation_std_rad: float = math.inf
    inliers: int = 0
    rms_m: float = math.inf
    iterations: int = 0


def clean_points(points: Any, min_range_m: float = 0.0, max_points: int | None = None) -> np.ndarray | None:
    """Finite (N, 2) float points beyond ``min_range_m`` [m], thinned evenly to ``max_points``; None if malformed."""
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        return None
    if p.ndim != 2 or p.shape[1] != 2:
        if p.size == 0:
            return np.empty((0, 2))
        return None
    keep = np.isfinite(p).all(axis=1)
    if min_range_m > 0.0:
        keep &= (p[:, 0] ** 2 + p[:, 1] ** 2) >= min_range_m**2
    p = p[keep]
    if max_points is not None and len(p) > max_points:
        p = p[np.linspace(0, len(p) - 1, max_points).round().astype(int)]
    return p


class ScanMatcher:
    """Point-to-line ICP between two 2-D scans (Censi 2008), brute-force nearest neighbours.

    Args:
        config: Matcher settings (defaults: tuned for a ~120-beam, 1 cm noise, 6 m scan).
    """

    def __init__(self, config: MatcherConfig | None = None) -> None:
        self.config = config if config is not None else MatcherConfig()

    def prepare(self, points: Any) -> PreparedScan | None:
        """Fit each point's local line (PCA of its nearest neighbours) and keep the points on a line.

        Returns None when fewer than ``min_points`` points are usable (malformed input included).
        """
        c = self.config
        p = clean_points(points, c.min_range_m, c.max_points)
        if p is None or len(p) < c.min_points:
            return None
        p = p[np.argsort(np.arctan2(p[:, 1], p[:, 0]), kind="stable")]  # bearing order: neighbours on a surface
        half_k = c.normal_neighbours // 2
        idx = (np.arange(len(p))[:, None] + np.arange(-half_k, half_k + 1)[None, :]) % len(p)
        nb = p[idx]  # (N, k, 2)
        off = nb - p[:, None, :]
        w = ((off * off).sum(axis=2) <= c.normal_radius_m**2).astype(float)
        cnt = w.sum(axis=1)
        mean = (nb * w[:, :, None]).sum(axis=1) / np.maximum(cnt, 1.0)[:, None]
        d = (nb - mean[:, None, :]) * w[:, :, None]
        sxx = (d[:, :, 0] ** 2).sum(axis=1)
        syy = (d[:, :, 1] ** 2).sum(axis=1)
        sxy = (d[:, :, 0] * d[:, :, 1]).sum(axis=1)
        half = 0.5 * (sxx - syy)
        root = np.sqrt(half * half + sxy * sxy)
        lam_big = 0.5 * (sxx + syy) + root
        lam_small = 0.5 * (sxx + syy) - root
        ang = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)  # direction of the local line
        normals = np.column_stack((-np.sin(ang), np.cos(ang)))
        valid = (cnt >= 3) & (lam_big > 0.0) & (lam_small <= c.max_line_flatness * lam_big)
        if int(valid.sum()) < c.min_points:
            return None
        pts, nrm = p[valid].copy(), normals[valid].copy()
        return PreparedScan(points=pts, normals=nrm, offsets=(pts * nrm).sum(axis=1), sq_norms=(pts * pts).sum(axis=1))

    def match(self, reference: PreparedScan, current: Any,
              guess: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> ScanMatch:
        """Align ``current`` (points, its robot frame) to ``reference``, starting at ``guess``.

        Args:
            reference: From :meth:`prepare`.
            current: (M, 2) points [m] in the current robot frame.
            guess: Initial ``(x_m, y_m, rotation_rad)`` of the current frame in the reference frame
                (e.g. from odometry).

        Returns:
            The :class:`ScanMatch` (``ok`` False with a reason when it is not confident).
        """
        c = self.config
        cur = clean_points(current, c.min_range_m, c.max_points)
        if cur is None or len(cur) < c.min_points or len(reference.points) < c.min_points:
            return ScanMatch(False, "too_few_points")
        gx, gy, gphi = (float(v) for v in guess)
        if not (math.isfinite(gx) and math.isfinite(gy) and math.isfinite(gphi)):
            gx, gy, gphi = 0.0, 0.0, 0.0
        rp, rr = reference.points, reference.sq_norms
        lines = np.column_stack((reference.normals, reference.offsets))  # one gather per iteration
        rp_t2 = -2.0 * rp.T
        tx, ty, phi = gx, gy, gphi
        prior = (c.range_noise_m / c.translation_prior_m) ** 2  # weak prior, in units of point noise
        inv_noise2 = 1.0 / c.range_noise_m**2
        gate = c.gate_initial_m
        converged = False
        it = 0
        h = np.zeros((3, 3))
        res = w = np.zeros(0)
        rows = np.arange(len(cur))
        jac = np.empty((len(cur), 3))
        prev = (0.0, 0.0, 0.0)
        for it in range(1, c.max_iterations + 1):  # noqa: B007 - `it` is reported
            cs, sn = math.cos(phi), math.sin(phi)
            q = cur @ np.array([[cs, sn], [-sn, cs]])
            q[:, 0] += tx
            q[:, 1] += ty
            d2 = q @ rp_t2
            d2 += rr
            j = d2.argmin(axis=1)
            qq = (q * q).sum(axis=1)
            dmin2 = d2[rows, j] + qq
            lj = lines[j]
            n = lj[:, :2]
            res = (q * n).sum(axis=1) - lj[:, 2]
            cauchy = max(c.cauchy_scale_m, 0.25 * gate)  # wide while the gate is wide
            w = (dmin2 <= gate * gate) / (1.0 + (res / cauchy) ** 2)
            jac[:, :2] = n
            jac[:, 2] = n[:, 1] * q[:, 0] - n[:, 0] * q[:, 1]
            jw = jac * w[:, None]
            h = jac.T @ jw
            g = jw.T @ res
            g[0] += prior * (tx - gx)
            g[1] += prior * (ty - gy)
            h[0, 0] += prior
            h[1, 1] += prior
            step = _remapped_step(h, g, c.min_information)
            if step is None:
                return ScanMatch(False, "singular", phi, tx, ty, iterations=it)
            dx, dy, dphi = step
            if not (math.isfinite(dx) and math.isfinite(dy) and math.isfinite(dphi)):
                return ScanMatch(False, "singular", phi, tx, ty, iterations=it)
            final = gate <= c.gate_final_m
            # a 2-cycle of associations (this step undoes the last one): stop half way
            cycle = final and abs(dphi + prev[2]) < 0.1 * abs(dphi) + 1e-12 and \
                math.hypot(dx + prev[0], dy + prev[1]) < 0.1 * math.hypot(dx, dy) + 1e-12
            if cycle:
                dx, dy, dphi = 0.5 * dx, 0.5 * dy, 0.5 * dphi
            cd, sd = math.cos(dphi), math.sin(dphi)
            tx, ty = cd * tx - sd * ty + dx, sd * tx + cd * ty + dy
            phi += dphi
            prev = (dx, dy, dphi)
            small = abs(dphi) < c.tolerance_rad and math.hypot(dx, dy) < c.tolerance_m
            if final and (small or cycle):
                converged = True
                break
            gate = max(c.gate_final_m, gate * c.gate_decay)
        h = h * inv_noise2
        inl = w > 0.5
        n_in = int(inl.sum())
        rms = float(math.sqrt(float(np.mean(res[inl] ** 2)))) if n_in else math.inf
        dof = max(1, n_in - 3)
        scale2 = max(1.0, float(np.sum(w * res * res)) * inv_noise2 / dof)
        try:
            cov = np.linalg.inv(h) * scale2
            rot_std = float(math.sqrt(max(0.0, float(cov[2, 2]))))
        except np.linalg.LinAlgError:
            rot_std = math.inf
        if not math.isfinite(rot_std):
            rot_std = math.inf
        phi = wrap_angle(phi)
        done = ScanMatch(True, "ok", phi, tx, ty, rot_std, n_in, rms, it)
        if n_in < c.min_points or n_in < c.min_inlier_fraction * len(cur):
            return replace(done, ok=False, reason="few_inliers")
        if not converged:
            return replace(done, ok=False, reason="not_converged")
        if rms > c.max_rms_m:
            return replace(done, ok=False, reason="large_residual")
        if rot_std > c.max_rotation_std_rad:
            return replace(done, ok=False, reason="rotation_unobservable")
        return done


def _remapped_step(h: np.ndarray, g: np.ndarray, min_information: float) -> tuple[float, float, float] | None:
    """Gauss-Newton step ``-h^-1 g`` over ``(x, y, phi)``, with no step along a degenerate translation.

    Solution remapping (Zhang, Kaess & Singh 2016, "On degeneracy of optimization-based state estimation
    problems", ICRA): when the translation block of ``h`` has an eigenvalue below ``min_information``
    times the other (a corridor constrains only the cross-corridor translation), the step is solved in
    the well-constrained translation direction and the rotation only, so noisy normals cannot walk
    the estimate along the corridor. Plain floats (a 3x3 by hand is cheaper than numpy's wrappers).
    Returns None when the system is singular.
    """
    a, b, d = float(h[0, 0]), float(h[0, 1]), float(h[1, 1])
    e, f, k = float(h[0, 2]), float(h[1, 2]), float(h[2, 2])
    g0, g1, g2 = float(g[0]), float(g[1]), float(g[2])
    half = 0.5 * (a - d)
    root = math.sqrt(half * half + b * b)
    lam_big, lam_small = 0.5 * (a + d) + root, 0.5 * (a + d) - root
    if lam_small < min_information * lam_big:
        # the well-constrained direction u: eigenvector of lam_big
        ux, uy = (b, lam_big - a) if abs(b) > 1e-12 * (abs(a) + abs(d)) else ((1.0, 0.0) if a >= d else (0.0, 1.0))
        nrm = math.hypot(ux, uy)
        ux, uy = ux / nrm, uy / nrm
        huu = a * ux * ux + 2.0 * b * ux * uy + d * uy * uy
        hup = e * ux + f * uy
        gu = g0 * ux + g1 * uy
        det = huu * k - hup * hup
        if not det > 1e-12 * max(huu * k, 1e-300):
            return None
        alpha = -(k * gu - hup * g2) / det
        dphi = -(huu * g2 - hup * gu) / det
        return alpha * ux, alpha * uy, dphi
    # full 3x3 solve by cofactors
    c00, c01, c02 = d * k - f * f, e * f - b * k, b * f - d * e
    det = a * c00 + b * c01 + e * c02
    if not abs(det) > 1e-12 * max(abs(a * d * k), 1e-300):
        return None
    c11, c12, c22 = a * k - e * e, b * e - a * f, a * d - b * b
    return (-(c00 * g0 + c01 * g1 + c02 * g2) / det, -(c01 * g0 + c11 * g1 + c12 * g2) / det,
            -(c02 * g0 + c12 * g1 + c22 * g2) / det)


def _sqdist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distances (len(a), len(b)) between two point sets [m^2]."""
    dx = a[:, 0, None] - b[None, :, 0]
    dy = a[:, 1, None] - b[None, :, 1]
    return dx * dx + dy * dy


# ---------------------------------------------------------------------------------------------- the estimator
#: How a heading error propagates into the odometry position (``DriftEstimatorConfig.odometry_model``).
ODOMETRY_MODELS = ("gyro-bias", "frame-rotation")

@dataclass(frozen=True)
class DriftEstimatorConfig:
    """Settings of :class:`HeadingDriftEstimator`.

    Attributes:
        prior_bias_rad_per_s: Prior bias [rad/s] (0: unknown; a calibrated robot can start from its value).
        prior_bias_std_rad_per_s: Prior std of the gyro bias [rad/s] (0.5 covers the paper's
            0.1 / 0.3 / 0.5 rad/s drift rates, Table I, at one sigma or better).
        bias_random_walk: Bias random-walk density [rad/s/sqrt(s)] (a slowly changing bias).
        min_match_interval_s: Shortest time between matched scans [s].
        max_match_interval_s: Longest time between matched scans [s].
        guess_tolerance_rad: Three-sigma heading error of the odometry's guess that the matcher is
            trusted to absorb; sets the interval ``tolerance / (3 sigma_b)``, clipped to the two above [rad].
        max_reference_age_s: A reference scan older than this (no usable scan since) is dropped [s].
        measurement_floor_rad: Floor of a match's rotation std (model error beyond the ICP's own) [rad].
        gate_sigma: Matches whose innovation exceeds this many sigmas are rejected [-].
        max_bias_rad_per_s: Matches implying a larger bias are rejected [rad/s].
        confident_bias_std_rad_per_s: :attr:`HeadingDriftEstimator.confident` below this bias std [rad/s].
        odometry_model: How the heading error reaches the odometry position (:data:`ODOMETRY_MODELS`):
            ``"gyro-bias"`` (dead reckoning: each increment is driven along the erroneous heading, so
            :meth:`HeadingDriftEstimator.correct` re-drives the increments along the corrected one) or
            ``"frame-rotation"`` (the whole odometry frame turns about the first pose, so ``correct``
            turns the pose back about it). A property of the robot's odometry, set by its integrator.
        matcher: The scan matcher's settings.
    """

    prior_bias_rad_per_s: float = 0.0
    prior_bias_std_rad_per_s: float = 0.5
    bias_random_walk: float = 1e-3
    min_match_interval_s: float = 0.1
    max_match_interval_s: float = 0.5
    guess_tolerance_rad: float = 0.1
    max_reference_age_s: float = 2.0
    measurement_floor_rad: float = 1.5e-3
    gate_sigma: float = 4.0
    max_bias_rad_per_s: float = 2.0
    confident_bias_std_rad_per_s: float = 0.02
    odometry_model: str = "gyro-bias"
    matcher: MatcherConfig = field(default_factory=MatcherConfig)

    def __post_init__(self) -> None:
        for name in ("prior_bias_std_rad_per_s", "min_match_interval_s", "max_match_interval_s",
                     "guess_tolerance_rad", "max_reference_age_s", "gate_sigma", "max_bias_rad_per_s",
                     "confident_bias_std_rad_per_s"):
            positive(name, getattr(self, name))
        real("prior_bias_rad_per_s", self.prior_bias_rad_per_s)
        nonnegative("bias_random_walk", self.bias_random_walk)
        nonnegative("measurement_floor_rad", self.measurement_floor_rad)
        if self.odometry_model not in ODOMETRY_MODELS:
            raise ConfigurationError("odometry_model", self.odometry_model, f"choose one of {list(ODOMETRY_MODELS)}")
        if self.max_match_interval_s < self.min_match_interval_s:
            raise ConfigurationError("max_match_interval_s", self.max_match_interval_s,
                                     f"must be >= min_match_interval_s={self.min_match_interval_s}")


@dataclass(frozen=True)
class DriftUpdate:
    """What one :meth:`HeadingDriftEstimator.update` did.

    Attributes:
        status: ``"init"``, ``"predicted"`` (no match due), ``"matched"`` (a match updated the filter),
            ``"rejected"`` (a match was tried and not used: see ``reason``), ``"no_scan"`` (too few usable
            points: no reference kept), ``"bad_pose"`` / ``"bad_time"`` (the input was ignored).
        reason: Details (the matcher's reason, ``"gated"``, ``"implausible_bias"``, ...), ``""`` if none.
        bias_rad_per_s: Bias estimate after the update [rad/s].
        bias_std_rad_per_s: Its std [rad/s].
        heading_error_rad: Accumulated heading error estimate ``theta_odom - theta_true`` [rad].
        heading_error_std_rad: Its std [rad].
        corrected: Drift-corrected pose.
    """

    status: str
    reason: str
    bias_rad_per_s: float
    bias_std_rad_per_s: float
    heading_error_rad: float
    heading_error_std_rad: float
    corrected: Pose2D


class HeadingDriftEstimator:
    r"""Online gyro-bias (odometry heading-drift) estimator with drift-corrected dead reckoning.

    Call :meth:`update` once per control tick with the odometry pose, the scan points in the robot
    frame and the time. State ``x = [e, b, e_ref]``: heading error ``e = theta_odom - theta_true``
    [rad], bias ``b`` [rad/s] (random walk), ``e_ref`` = ``e`` at the reference scan. Per tick
    ``e += b dt``; a match of the current scan against the reference measures
    ``z = (theta_odom - theta_odom,ref) - rotation_scan = e - e_ref`` with the matcher's variance.
    ``e(t0) = 0``: the odometry is taken as correct at the first update.

    The corrected pose (``odometry_model="gyro-bias"``, the default) integrates each odometry
    increment, expressed in the previous odometry body frame (the true chord, for a gyro-bias
    fault), along the corrected heading ``theta_odom - e_hat`` - the inverse of how a gyro bias
    propagates into dead reckoning. With ``"frame-rotation"`` it turns the odometry pose back by
    ``e_hat`` about the first pose instead.

    Args:
        config: Settings.
    """

    def __init__(self, config: DriftEstimatorConfig | None = None) -> None:
        self.config = config if config is not None else DriftEstimatorConfig()
        self.matcher = ScanMatcher(self.config.matcher)
        self.reset()

    def reset(self) -> None:
        """Forget everything: the next :meth:`update` starts afresh (odometry taken as correct then)."""
        self._x = np.array([0.0, float(self.config.prior_bias_rad_per_s), 0.0])
        sb2 = self.config.prior_bias_std_rad_per_s**2
        self._p = np.diag([0.0, sb2, 0.0])
        self._t: float | None = None
        self._odom: Pose2D | None = None
        self._corr: Pose2D | None = None
        self._start: Pose2D | None = None
        self._ref: PreparedScan | None = None
        self._ref_odom: Pose2D | None = None
        self._ref_t = 0.0
        self.last_match: ScanMatch | None = None
        self.n_matches = 0
        self.n_rejected = 0
        self.last: DriftUpdate | None = None

    # ----------------------------------------------------------------------------------- estimates
    @property
    def bias_rad_per_s(self) -> float:
        """Bias estimate [rad/s] (odometry yaw rate minus true yaw rate)."""
        return float(self._x[1])

    @property
    def bias_std_rad_per_s(self) -> float:
        """Std of the bias estimate [rad/s]."""
        return float(math.sqrt(max(0.0, self._p[1, 1])))

    @property
    def confident(self) -> bool:
        """At least one match used and the bias std below ``confident_bias_std_rad_per_s``."""
        return self.n_matches > 0 and self.bias_std_rad_per_s < self.config.confident_bias_std_rad_per_s

    def _horizon(self, t_s: float | None) -> float:
        if t_s is None or self._t is None or not math.isfinite(t_s):
            return 0.0
        return max(0.0, float(t_s) - self._t)

    def heading_error_rad(self, t_s: float | None = None) -> float:
        """Accumulated heading error ``theta_odom - theta_true`` [rad], predicted to ``t_s`` [s].

        Args:
            t_s: Time [s] (default: the last update's); earlier times give the last update's value.
        """
        return float(self._x[0] + self._x[1] * self._horizon(t_s))

    def heading_error_std_rad(self, t_s: float | None = None) -> float:
        """Std of :meth:`heading_error_rad` at ``t_s`` [s] (default: last update) [rad]."""
        h = self._horizon(t_s)
        p = self._p
        q = self.config.bias_random_walk**2
        var = p[0, 0] + 2.0 * h * p[0, 1] + h * h * p[1, 1] + q * h**3 / 3.0
        return float(math.sqrt(max(0.0, var)))

    def correct(self, odom_pose: Pose2D) -> Pose2D:
        """The drift-corrected pose for ``odom_pose``.

        For the pose of the last :meth:`update` this is the estimator's own corrected dead
        reckoning; for another pose, the increment from the last odometry pose is applied along the
        corrected heading (the state is not changed). Before any update the pose is returned as it
        is; a non-finite pose gives the last corrected pose.
        """
        if self._odom is None or self._corr is None:
            return odom_pose
        if not _finite_pose(odom_pose):
            return self._corr
        if odom_pose == self._odom:
            return self._corr
        return self._corrected(odom_pose, float(self._x[0]))

    # ----------------------------------------------------------------------------------- the tick
    def update(self, odom_pose: Pose2D, obstacles_in_robot: Any, t_s: float) -> DriftUpdate:
        """One tick: predict, match the scan if one is due, advance the corrected dead reckoning.

        Args:
            odom_pose: Odometry pose (odometry frame).
            obstacles_in_robot: (N, 2) scan points [m] in the robot frame (NaN rows are dropped).
            t_s: Time [s], non-decreasing.

        Returns:
            What happened (:class:`DriftUpdate`); bad input changes nothing and is flagged.
        """
        if not _finite_pose(odom_pose):
            return self._report("bad_pose", "non-finite odometry pose")
        try:
            t = float(t_s)
        except (TypeError, ValueError):
            return self._report("bad_time", f"t_s={t_s!r} is not a number")
        if not math.isfinite(t) or (self._t is not None and t < self._t):
            return self._report("bad_time", f"t_s={t_s!r} is not finite or goes back (last {self._t})")
        if self._t is None or self._odom is None or self._corr is None:
            self._t, self._odom, self._corr, self._start = t, odom_pose, odom_pose, odom_pose
            self._take_reference(obstacles_in_robot, odom_pose, t)
            return self._report("init", "")
        dt = t - self._t
        self._predict(dt)
        self._corr = self._corrected(odom_pose, float(self._x[0]))
        self._t, self._odom = t, odom_pose
        status, reason = "predicted", ""
        due = self._ref is None or (t - self._ref_t) >= self._interval_s() - 1e-9
        if due:
            scan = self.matcher.prepare(obstacles_in_robot)
            if scan is None:
                status, reason = "no_scan", "too few usable points"
                if self._ref is not None and t - self._ref_t > self.config.max_reference_age_s:
                    self._ref = None
            else:
                if self._ref is not None and self._ref_odom is not None:
                    status, reason = self._use_match(scan, obstacles_in_robot, odom_pose, t)
                    if status == "matched":  # the heading takes the fresh estimate at once
                        c = self._corr
                        if self.config.odometry_model == "frame-rotation":
                            self._corr = self._corrected(odom_pose, float(self._x[0]))
                        else:
                            self._corr = Pose2D(c.x, c.y, odom_pose.theta - float(self._x[0]))
                self._set_reference(scan, odom_pose, t)
        return self._report(status, reason)

    # ----------------------------------------------------------------------------------- internals
    def _interval_s(self) -> float:
        c = self.config
        sb = self.bias_std_rad_per_s
        want = c.guess_tolerance_rad / (3.0 * sb) if sb > 0.0 else c.max_match_interval_s
        return min(c.max_match_interval_s, max(c.min_match_interval_s, want))

    def _predict(self, dt: float) -> None:
        if dt <= 0.0:
            return
        f = np.array([[1.0, dt, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        q = self.config.bias_random_walk**2
        qm = np.array([[q * dt**3 / 3.0, q * dt**2 / 2.0, 0.0], [q * dt**2 / 2.0, q * dt, 0.0], [0.0, 0.0, 0.0]])
        self._x = f @ self._x
        self._p = f @ self._p @ f.T + qm

    def _use_match(self, scan: PreparedScan, points: Any, odom: Pose2D, t: float) -> tuple[str, str]:
        ref_odom = self._ref_odom
        if ref_odom is None or self._ref is None:  # the caller checks; kept for the type checker
            return "rejected", "no_reference"
        c, s = math.cos(ref_odom.theta), math.sin(ref_odom.theta)
        dx, dy = odom.x - ref_odom.x, odom.y - ref_odom.y
        dth_odom = wrap_angle(odom.theta - ref_odom.theta)
        pred = float(self._x[0] - self._x[2])  # predicted e - e_ref
        guess = (c * dx + s * dy, -s * dx + c * dy, dth_odom - pred)
        m = self.matcher.match(self._ref, points, guess)
        self.last_match = m
        if not m.ok:
            self.n_rejected += 1
            return "rejected", m.reason
        z = wrap_angle(dth_odom - m.rotation_rad)
        span = t - self._ref_t
        if span > 0.0 and abs(z) > self.config.max_bias_rad_per_s * span:
            self.n_rejected += 1
            return "rejected", "implausible_bias"
        hv = np.array([1.0, 0.0, -1.0])
        r = max(m.rotation_std_rad, self.config.measurement_floor_rad) ** 2
        ph = self._p @ hv
        innov_var = float(hv @ ph) + r
        nu = wrap_angle(z - pred)
        if nu * nu > self.config.gate_sigma**2 * innov_var:
            self.n_rejected += 1
            return "rejected", "gated"
        gain = ph / innov_var
        self._x = self._x + gain * nu
        ikh = np.eye(3) - np.outer(gain, hv)
        self._p = ikh @ self._p @ ikh.T + r * np.outer(gain, gain)  # Joseph form: stays symmetric, PSD
        self.n_matches += 1
        return "matched", ""

    def _take_reference(self, points: Any, odom: Pose2D, t: float) -> None:
        scan = self.matcher.prepare(points)
        if scan is not None:
            self._set_reference(scan, odom, t)

    def _set_reference(self, scan: PreparedScan, odom: Pose2D, t: float) -> None:
        """New reference scan; clone ``e`` into ``e_ref`` (stochastic cloning)."""
        self._ref, self._ref_odom, self._ref_t = scan, odom, t
        self._x[2] = self._x[0]
        p = self._p
        p[2, :] = p[0, :]
        p[:, 2] = p[:, 0]
        p[2, 2] = p[0, 0]

    def _corrected(self, odom: Pose2D, e: float) -> Pose2D:
        """The corrected pose for ``odom`` (the pose after the last update's) with heading error ``e``."""
        if self._corr is None or self._odom is None or self._start is None:  # before the first update
            return odom
        if self.config.odometry_model == "frame-rotation":
            s0 = self._start
            c, s = math.cos(e), math.sin(e)
            dx, dy = odom.x - s0.x, odom.y - s0.y
            return Pose2D(s0.x + c * dx + s * dy, s0.y - s * dx + c * dy, odom.theta - e)
        return self._advance(self._corr, self._odom, odom, e)

    @staticmethod
    def _advance(corr: Pose2D, odom_prev: Pose2D, odom: Pose2D, e: float) -> Pose2D:
        """Apply the odometry increment ``odom_prev -> odom`` to ``corr``; the new heading is ``odom.theta - e``."""
        c, s = math.cos(odom_prev.theta), math.sin(odom_prev.theta)
        dx, dy = odom.x - odom_prev.x, odom.y - odom_prev.y
        fwd, lat = c * dx + s * dy, -s * dx + c * dy  # the chord in the previous odometry body frame
        cc, sc = math.cos(corr.theta), math.sin(corr.theta)
        return Pose2D(corr.x + cc * fwd - sc * lat, corr.y + sc * fwd + cc * lat, odom.theta - e)

    def _report(self, status: str, reason: str) -> DriftUpdate:
        corr = self._corr if self._corr is not None else Pose2D(0.0, 0.0, 0.0)
        up = DriftUpdate(status, reason, self.bias_rad_per_s, self.bias_std_rad_per_s, self.heading_error_rad(),
                         self.heading_error_std_rad(), corr)
        self.last = up
        return up


def _finite_pose(pose: Any) -> bool:
    try:
        return bool(math.isfinite(pose.x) and math.isfinite(pose.y) and math.isfinite(pose.theta))
    except (AttributeError, TypeError):
        return False
