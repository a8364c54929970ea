"""QP backends: one small dense QP per tick, solved with as little glue as possible.

All backends solve ``min 1/2 x'Px + q'x  s.t.  G x <= h,  A x = b`` and return
``(x or None, status, solve_time_s)``. Shapes stay fixed across ticks, so the
persistent backends set up once and only update data afterwards.

* ``"daqp"`` (default): a persistent :class:`daqp.Model`, updated in place.
  Dual active-set, exact to machine precision on these problems; DESIGN.md
  measured ~5-7 us per solve on this machine.
* ``"osqp"``: OSQP's own object with a dense sparsity pattern, ``update()`` of
  the values, warm start, eps 1e-7 and solution polishing (so it agrees with
  DAQP to ~1e-7; at its defaults OSQP is off by ~1e-2), and a fixed-rho retry
  for the few ticks that adaptive rho does not solve (see :class:`OsqpBackend`).
* ``"casadi"``: CasADi's ``conic`` interface to DAQP (or ``"casadi:PLUGIN"``,
  e.g. ``casadi:qpoases``), called through ``Function.buffer()`` on
  preallocated column-major arrays: no Python-side conversion per call.
  CasADi gives no status through the buffer call, so the answer is checked
  against every row instead (violation > 1e-7 = failure).
* ``"qpsolvers:NAME"`` (or a bare NAME known to qpsolvers, e.g. ``"quadprog"``,
  ``"clarabel"``): ``qpsolvers.solve_problem`` per call; slow, for comparison.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .exceptions import UnknownBackend

__all__ = [
    "QPBackend",
    "DaqpBackend",
    "OsqpBackend",
    "CasadiBackend",
    "QpsolversBackend",
    "make_backend",
    "available_backends",
]

_BIG = 1.0e30  # DAQP's "no bound" value (its fval_bound default)


class QPBackend:
    """Interface of a QP backend."""

    name: str = "base"

    def solve(
        self, P: np.ndarray, q: np.ndarray, G: np.ndarray, h: np.ndarray, A: np.ndarray, b: np.ndarray
    ) -> tuple[np.ndarray | None, str, float]:
        """Solve one QP; returns (x or None, status text, solver time [s])."""
        raise NotImplementedError

    def solve_stacked(
        self, P: np.ndarray, q: np.ndarray, M: np.ndarray, upper: np.ndarray, lower: np.ndarray, n_eq: int,
        P_changed: bool = True,
    ) -> tuple[np.ndarray | None, str, float]:
        """Solve with rows stacked as ``M = [A; G]``, ``upper = [b; h]`` (``lower[:n_eq] = b``).

        The controller keeps its rows in this layout; backends that can read it
        directly (DAQP) override this to skip the split and copies. ``P_changed=False``
        promises that P equals the previous call's (a persistent backend may skip it).
        """
        return self.solve(P, q, M[n_eq:], upper[n_eq:], M[:n_eq], upper[:n_eq])


_DAQP_STATUS = {
    1: "optimal",
    2: "soft_optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration_limit",
    -5: "nonconvex",
    -6: "overdetermined_initial_active_set",
}


class DaqpBackend(QPBackend):
    """Persistent DAQP model (set up once per shape, then ``update`` + ``solve``).

    Args:
        primal_tol: DAQP's primal feasibility tolerance (its default 1e-6 is
            tightened here to 1e-10 so every row holds to 1e-9).
    """

    name = "daqp"

    def __init__(self, primal_tol: float = 1e-10, **settings: Any) -> None:
        import daqp

        self._daqp = daqp
        self._model: Any = None
        self._shape: tuple[int, int, int] | None = None
        self._last_P: np.ndarray | None = None
        self._settings = {"primal_tol": primal_tol, **settings}

    def solve(
        self, P: np.ndarray, q: np.ndarray, G: np.ndarray, h: np.ndarray, A: np.ndarray, b: np.ndarray
    ) -> tuple[np.ndarray | None, str, float]:
        M = np.vstack((A, G))
        upper = np.concatenate((b, h))
        lower = np.concatenate((b, np.full(G.shape[0], -_BIG)))
        return self.solve_stacked(P, q, M, upper, lower, A.shape[0])

    def _run(self, t0: float) -> tuple[np.ndarray | None, str, float]:
        x, _f, flag, _info = self._model.solve()
        dt = time.perf_counter() - t0
        if flag != 1:
            self._shape = None  # rebuild the workspace next time
            return None, _DAQP_STATUS.get(int(flag), f"daqp_exitflag_{int(flag)}"), dt
        return np.array(x, dtype=float), "optimal", dt  # a copy: DAQP may reuse its buffer

    def solve_stacked(
        self, P: np.ndarray, q: np.ndarray, M: np.ndarray, upper: np.ndarray, lower: np.ndarray, n_eq: int,
        P_changed: bool = True,
    ) -> tuple[np.ndarray | None, str, float]:
        shape = (P.shape[0], n_eq, M.shape[0] - n_eq)
        t0 = time.perf_counter()
        if shape != self._shape:
            sense = np.zeros(M.shape[0], dtype=np.int32)
            sense[:n_eq] = 5
            self._model = self._daqp.Model()
            flag = self._model.setup(P, q, M, upper, lower, sense)
            self._model.settings = dict(self._settings)
            if isinstance(flag, tuple):
                flag = flag[0]
            if flag < 0:
                return None, f"setup_failed_{_DAQP_STATUS.get(int(flag), flag)}", time.perf_counter() - t0
            self._shape = shape
        else:
            # skip H only when it is the same buffer as last time, unchanged (two controllers may share a backend)
            same_P = not P_changed and P is self._last_P
            self._model.update(H=None if same_P else P, f=q, A=M, bupper=upper, blower=lower)
        self._last_P = P
        return self._run(t0)


class OsqpBackend(QPBackend):
    """OSQP's own solver objects, set up once, values updated each tick, warm started.

    Measured on 20,000 ordinary ticks against DAQP (``benchmarks/bench_osqp.py``): with
    OSQP's adaptive rho and eps 1e-7, about 6 ticks in 1,000 end with
    ``maximum_iterations_reached`` even after 50,000 iterations (ADMM crawls on some active
    sets of the barrier rows with the slack's 1e3 linear cost). Those ticks solve with a
    fixed ``rho = 0.1`` (all of 67 collected ones; ``rho = 1`` solves 65), which is slower
    on ordinary ticks. So each tick is first solved with adaptive rho (capped at
    ``max_iter``), and only a tick that this does not solve is solved again, from the same
    data, by a solver with fixed rho 0.1, then 1.0 (``retry_max_iter`` each). All use
    eps 1e-7 and solution polishing, so an accepted answer agrees with DAQP to ~1e-6
    (~1e-14 when the polish succeeds). Measured: 0 fallbacks in 20,000 ordinary ticks.

    Args:
        eps: Absolute and relative tolerance.
        max_iter: Iteration cap of the first (adaptive-rho) attempt.
        retry_max_iter: Iteration cap of each fixed-rho retry (0: no retry).
        **settings: Any other OSQP setting, for both solvers.
    """

    name = "osqp"

    def __init__(self, eps: float = 1e-7, max_iter: int = 4000, retry_max_iter: int = 50000,
                 **settings: Any) -> None:
        import osqp
        import scipy.sparse as sp

        self._osqp = osqp
        self._sp = sp
        self._shape: tuple[int, int, int] | None = None
        base = dict(eps_abs=eps, eps_rel=eps, polishing=True, polish_refine_iter=10, verbose=False)
        self._settings = [{**base, "max_iter": max_iter, **settings}]
        if retry_max_iter > 0:
            for rho in (0.1, 1.0):
                self._settings.append({**base, "max_iter": retry_max_iter, "adaptive_rho": False, "rho": rho,
                                       **settings})
        self._solvers: list[Any] = []
        self._fresh: list[bool] = []

    def _pattern(self, P: np.ndarray, M: np.ndarray) -> None:
        n, m = P.shape[0], M.shape[0]
        iu = np.triu_indices(n)
        order = np.lexsort((iu[0], iu[1]))  # column-major order of the upper triangle, as CSC stores it
        self._pr, self._pc = iu[0][order], iu[1][order]
        rr, cc = np.meshgrid(np.arange(m), np.arange(n), indexing="ij")
        self._ar, self._ac = rr.ravel(order="F"), cc.ravel(order="F")

    def _run(self, k: int, P: np.ndarray, q: np.ndarray, M: np.ndarray, lo: np.ndarray, up: np.ndarray) -> Any:
        Px, Ax = P[self._pr, self._pc], M[self._ar, self._ac]
        if self._solvers[k] is None:
            sp = self._sp
            Pm = sp.csc_matrix((Px, (self._pr, self._pc)), shape=P.shape)
            Am = sp.csc_matrix((Ax, (self._ar, self._ac)), shape=M.shape)
            Pm.data, Am.data = Px.copy(), Ax.copy()  # keep explicit zeros in the pattern
            self._solvers[k] = self._osqp.OSQP()
            self._solvers[k].setup(Pm, q, Am, lo, up, **self._settings[k])
        else:
            self._solvers[k].update(q=q, l=lo, u=up, Px=Px, Ax=Ax)
        return self._solvers[k].solve(raise_error=False)

    def solve(
        self, P: np.ndarray, q: np.ndarray, G: np.ndarray, h: np.ndarray, A: np.ndarray, b: np.ndarray
    ) -> tuple[np.ndarray | None, str, float]:
        me, mi = A.shape[0], G.shape[0]
        shape = (P.shape[0], me, mi)
        M = np.vstack((A, G))
        lo = np.concatenate((b, np.full(mi, -np.inf)))
        up = np.concatenate((b, h))
        t0 = time.perf_counter()
        if shape != self._shape:
            self._pattern(P, M)
            self._solvers = [None] * len(self._settings)
            self._shape = shape
        status = "no_attempt"
        for k in range(len(self._settings)):
            res = self._run(k, P, q, M, lo, up)
            status = str(res.info.status).lower().replace(" ", "_")
            if res.info.status_val == 1 and res.x is not None and np.all(np.isfinite(res.x)):
                label = "optimal" if k == 0 else "optimal (fixed-rho retry)"
                return np.asarray(res.x, dtype=float), label, time.perf_counter() - t0
            self._solvers[k] = None  # a failed solver starts cold next time
        return None, status, time.perf_counter() - t0


class CasadiBackend(QPBackend):
    """CasADi ``conic`` (DAQP plugin by default) through ``Function.buffer()``.

    Args:
        plugin: CasADi conic plugin name (``"daqp"``, ``"qpoases"``, ``"osqp"``, ``"highs"``).
        feasibility_tol: An answer breaking a row by more than this counts as a failure.
    """

    def __init__(self, plugin: str = "daqp", feasibility_tol: float = 1e-7, **options: Any) -> None:
        import casadi

        self._ca = casadi
        self.plugin = plugin
        self.name = f"casadi:{plugin}"
        self._tol = feasibility_tol
        self._options = {"error_on_fail": False, **options}
        if plugin == "qpoases":
            self._options.setdefault("printLevel", "none")
        self._shape: tuple[int, int, int] | None = None

    def _setup(self, n: int, m: int) -> None:
        ca = self._ca
        f = ca.conic("bsc_qp", self.plugin, {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)}, self._options)
        self._f = f
        self._H = np.zeros((n, n), order="F")
        self._g = np.zeros(n)
        self._M = np.zeros((m, n), order="F")
        self._lba = np.zeros(m)
        self._uba = np.zeros(m)
        self._lbx = np.full(n, -np.inf)
        self._ubx = np.full(n, np.inf)
        self._x = np.zeros(n)
        buf, trigger = f.buffer()
        self._views = []
        for key, arr in (("h", self._H), ("g", self._g), ("a", self._M), ("lba", self._lba), ("uba", self._uba),
                         ("lbx", self._lbx), ("ubx", self._ubx)):
            view = arr.ravel(order="K").data  # a memoryview on the preallocated array
            self._views.append(view)
            buf.set_arg(f.index_in(key), view)
        xview = self._x.data
        self._views.append(xview)
        buf.set_res(f.index_out("x"), xview)
        self._buf, self._trigger = buf, trigger

    def solve(
        self, P: np.ndarray, q: np.ndarray, G: np.ndarray, h: np.ndarray, A: np.ndarray, b: np.ndarray
    ) -> tuple[np.ndarray | None, str, float]:
        n = P.shape[0]
        me, mi = A.shape[0], G.shape[0]
        if (n, me, mi) != self._shape:
            self._setup(n, me + mi)
            self._shape = (n, me, mi)
            self._lba[me:] = -np.inf
        self._H[:] = P
        self._g[:] = q
        self._M[:me] = A
        self._M[me:] = G
        self._lba[:me] = b
        self._uba[:me] = b
        self._uba[me:] = h
        t0 = time.perf_counter()
        self._trigger()
        dt = time.perf_counter() - t0
        x = self._x.copy()
        if not np.isfinite(x).all():
            return None, "no_solution", dt
        viol = float(np.max(G @ x - h, initial=0.0))
        if me:
            viol = max(viol, float(np.max(np.abs(A @ x - b))))
        if viol > self._tol:
            return None, f"infeasible_or_failed (row violation {viol:.2e})", dt
        return x, "optimal", dt


class QpsolversBackend(QPBackend):
    """Any solver installed for qpsolvers, through ``qpsolvers.solve_problem``."""

    def __init__(self, solver: str, **options: Any) -> None:
        import qpsolvers

        self._qp = qpsolvers
        self.solver = solver
        self.name = f"qpsolvers:{solver}"
        self._options = options

    def solve(
        self, P: np.ndarray, q: np.ndarray, G: np.ndarray, h: np.ndarray, A: np.ndarray, b: np.ndarray
    ) -> tuple[np.ndarray | None, str, float]:
        problem = self._qp.Problem(P, q, G, h, A if A.shape[0] else None, b if A.shape[0] else None)
        t0 = time.perf_counter()
        try:
            sol = self._qp.solve_problem(problem, solver=self.solver, **self._options)
        except Exception as exc:  # a backend error must become a flagged fallback
            return None, f"error: {exc!r}", time.perf_counter() - t0
        dt = time.perf_counter() - t0
        if not sol.found or sol.x is None:
            return None, "not_found", dt
        return np.asarray(sol.x, dtype=float), "optimal", dt


def available_backends() -> list[str]:
    """Backend names accepted by :func:`make_backend` on this installation."""
    names: list[str] = []
    try:
        import daqp  # noqa: F401

        names.append("daqp")
    except ImportError:
        pass
    try:
        import osqp  # noqa: F401
        import scipy  # noqa: F401

        names.append("osqp")
    except ImportError:
        pass
    try:
        import casadi  # noqa: F401

        names.append("casadi")
    except ImportError:
        pass
    try:
        import qpsolvers

        names += [f"qpsolvers:{s}" for s in qpsolvers.available_solvers]
    except ImportError:
        pass
    return names


def make_backend(backend: str | QPBackend, **options: Any) -> QPBackend:
    """Build a backend from its name (see the module docstring) or pass one through.

    Only the named backend's package is imported (a controller on DAQP never loads OSQP, CasADi or
    qpsolvers: start-up time); :func:`available_backends` is consulted only to name the valid choices
    when the name is unknown or its package is missing.
    """
    if isinstance(backend, QPBackend):
        return backend
    if not isinstance(backend, str):
        raise UnknownBackend(repr(backend), available_backends())
    try:
        if backend == "daqp":
            return DaqpBackend(**options)
        if backend == "osqp":
            return OsqpBackend(**options)
        if backend == "casadi" or backend.startswith("casadi:"):
            return CasadiBackend(backend.partition(":")[2] or "daqp", **options)
    except ImportError:
        pass  # as before: a bare name may still be one of qpsolvers' solvers
    try:
        import qpsolvers
    except ImportError:
        raise UnknownBackend(backend, available_backends()) from None
    name = backend.removeprefix("qpsolvers:")
    if name in qpsolvers.available_solvers:
        return QpsolversBackend(name, **options)
    raise UnknownBackend(backend, available_backends())
