"""QP backends of the differential IK: ``solve(H, c, lb, ub, G=None, h=None) -> (x or None, status)``
for ``min 1/2 x^T H x + c^T x`` s.t. ``lb <= x <= ub`` and, when given, ``G x <= h``.

- ``"box"`` (the default of :class:`~planner.ik.DifferentialIK`) is not here: it is the compiled
  exact active-set solve inside the tick kernel (:mod:`planner.ik._kernels`), for boxes only. When a
  limit contributes general rows, the box solution is still tried first, and kept when it meets them;
  a tick whose rows it violates goes to :data:`GENERAL_DEFAULT` (DAQP, also exact: a dual active-set
  method; OSQP with the exact polish when DAQP is not installed) instead.
- OSQP (:class:`OSQPBackend`) is set up once and updated in place with warm start; DAQP and quadprog
  are called directly; any other ``qpsolvers`` backend goes through ``qpsolvers.solve_problem``.

``qpsolvers`` itself (about 0.8 s to import, with ``scipy.sparse``) is imported only where it is used:
for a backend other than the three direct ones, and to list the installed backends in an error.
"""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np

from planner import _numba_cache
from planner.errors import InputError
from planner.ik._kernels import POLISH_COMPILE_SECONDS, POLISH_KERNELS, polish_box, polish_general

__all__ = ["BOX", "GENERAL_DEFAULT", "DAQPBackend", "OSQPBackend", "QuadprogBackend", "general_default",
           "make_backend", "solve_with_rows"]

#: name of the compiled box-QP solver (the default)
BOX = "box"
#: the backend used for ticks with general inequality rows when the solver is :data:`BOX` (DAQP, from
#: the ``[solvers]`` extra; OSQP, a core dependency, when DAQP is not installed: see
#: :func:`general_default`)
GENERAL_DEFAULT = "daqp"


def installed(name: str) -> bool:
    """Whether the QP solver ``name`` is installed. The direct backends (``osqp``, ``daqp``,
    ``quadprog``) are found by their module, without importing ``qpsolvers``; any other name is looked
    up in ``qpsolvers.available_solvers``."""
    if name in _DIRECT:
        return importlib.util.find_spec(name) is not None
    import qpsolvers

    return name in qpsolvers.available_solvers


def general_default() -> str:
    """:data:`GENERAL_DEFAULT` if installed, else ``"osqp"`` (polished to the exact optimum as well)."""
    return GENERAL_DEFAULT if installed(GENERAL_DEFAULT) else "osqp"


class OSQPBackend:
    """OSQP set up once, then updated in place each tick (cost matrix values, vectors) with warm start.

    Default settings: ``eps_rel = 1e-6`` (OSQP's default 1e-3 is as large as a whole 1 ms step of joint
    motion) and ``eps_abs = 1e-9``, so the relative test decides: the cost's scale can be tiny (a
    seven-joint arm holding its tool still is driven only by the 1e-6 posture weight, and with ``eps_abs =
    1e-6`` OSQP stopped at ``v = 0`` there); warm start on. Polishing is done here rather than by OSQP
    (``polish=True``, the default): OSQP 1.1's own polishing prints to stdout on every solve where no
    bound is active. The method is the same (exact solve on the active set read from OSQP's duals, kept
    only if it satisfies the KKT conditions), and it returns the exact optimum, also with general rows
    ``G x <= h`` (there the free variables and the active rows solve their KKT system; when the
    polished point fails the check, OSQP's iterate is returned, rows holding to OSQP's tolerances).
    Both polishes are compiled (:func:`~planner.ik._kernels.polish_box`,
    :func:`~planner.ik._kernels.polish_general`): in numpy the one with rows cost about 200 us a tick,
    more than OSQP's own solve. Every tick goes through OSQP's compiled binding (the wrapper's update
    and solve only when it is absent); infinite bounds are handed to it as OSQP's infinity (1e30), as
    the wrapper does.
    Override OSQP's settings with ``solver_options`` (plus ``polish=False`` to keep OSQP's
    iterate as is); a name OSQP does not know is an InputError listing the ones it does.

    After a failed solve (or :meth:`reset`) the next solve sets up a fresh workspace (about 0.2 ms, on
    failures only): OSQP refuses every later update once it was handed a matrix it could not factor, so
    keeping the old workspace would turn one bad tick into failures for good. A change in the number
    of general rows also sets up a new workspace.
    """

    name = "osqp"
    defaults: dict[str, Any] = {  # noqa: RUF012
        "eps_abs": 1e-9,
        "eps_rel": 1e-6,
        "polishing": False,
        "warm_starting": True,
        "verbose": False,
        "max_iter": 4000,
    }

    def __init__(self, n: int, options: dict[str, Any]) -> None:
        import osqp
        from osqp.interface import SolverStatus

        options = dict(options)
        self.polish = bool(options.pop("polish", True))
        _check_setting_names("OSQP", options, _osqp_setting_names())
        self._osqp = osqp
        self._n = n
        rows, cols = np.triu_indices(n)
        order = np.lexsort((rows, cols))  # CSC order: by column, then row
        self._rows, self._cols = rows[order], cols[order]
        self._settings = {**self.defaults, **options}
        self._ok = (int(SolverStatus.OSQP_SOLVED), int(SolverStatus.OSQP_SOLVED_INACCURATE))
        self._infty = float(osqp.constant("OSQP_INFTY"))
        self._x = np.zeros(n)
        self._bounds = (np.zeros(n), np.zeros(n))  # the box handed to OSQP, infinities as its 1e30
        self._m = 0  # general rows of the current workspace
        self.polished = 0  # solves whose polished solution passed the KKT check
        self.rebuilds = 0  # workspaces set up again after a failed solve or a reset
        self._raw: Any = None
        self._setup(first=True)

    def _setup(self, *, first: bool = False, m: int = 0) -> None:
        """Set up a fresh OSQP workspace (at construction, after a failure or a reset, or for ``m``
        general rows)."""
        import scipy.sparse as sp

        n = self._n
        indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])
        H0 = np.eye(n)
        P = sp.csc_matrix((H0[self._rows, self._cols], self._rows.astype(np.int64), indptr), shape=(n, n))
        # constraint rows [I; G] with a dense pattern for G (column-major values, updated in place)
        pattern = np.vstack([np.eye(n), np.ones((m, n))])
        A = sp.csc_matrix(pattern)
        solver = self._osqp.OSQP()
        try:
            solver.setup(P, np.zeros(n), A, -np.ones(n + m), np.ones(n + m), **self._settings)
        except (TypeError, ValueError, AssertionError) as exc:  # a setting OSQP refuses (bad value)
            raise InputError(f"OSQP refused solver_options {self._settings}: {exc}",
                             item="solver_options") from None  # fmt: skip
        self._solver = solver
        self._stale = False
        self._m = m
        self._A_pattern = pattern.T != 0  # column-major nonzeros: the order of OSQP's A values
        # the compiled binding behind osqp.OSQP (same backend): calling it directly skips the wrapper's
        # per-call bookkeeping (derivative cache, info namespace); fall back to the public API if absent
        # (or if a caller switched the fast path off by setting ``_raw = None``)
        if first or self._raw is not None:
            raw = getattr(solver, "_solver", None)
            self._raw = raw if raw is not None and hasattr(raw, "update_data_vec") else None

    def reset(self) -> None:
        """Start over: the next solve sets up a fresh workspace (no warm start, no state of a failure)."""
        self._stale = True

    def solve(self, H, c, lb, ub, G=None, h=None):
        m = 0 if G is None else G.shape[0]
        if self._stale or m != self._m:
            # a failed solve can leave the workspace unusable (a non-finite matrix makes OSQP refuse
            # every later update: "new KKT matrix is not quasidefinite"), so it is rebuilt first
            if self._stale:
                self.rebuilds += 1
            self._setup(m=m)
        px = H[self._rows, self._cols]
        if self.polish:
            _numba_cache.announce("IK polish", POLISH_KERNELS, POLISH_COMPILE_SECONDS)
        if m:
            return self._solve_general(H, px, c, lb, ub, G, h)
        lo, up = self._bounds
        np.maximum(lb, -self._infty, out=lo)
        np.minimum(ub, self._infty, out=up)
        x, y, failure = self._update_and_solve(px, None, c, lo, up)
        if failure is not None:
            return None, failure
        if self.polish and polish_box(H, c, lb, ub, x, y, self._x):
            self.polished += 1
            return self._x.copy(), "solved"  # a new array: the next solve reuses self._x
        return x, "solved"

    def _solve_general(self, H, px, c, lb, ub, G, h):
        n = self._n
        A = np.vstack([np.eye(n), G])
        ax = A.T[self._A_pattern]  # the values in CSC order (column by column)
        big = self._infty  # the rows have no lower bound
        low = np.concatenate([np.maximum(lb, -big), np.full(G.shape[0], -big)])
        up = np.minimum(np.concatenate([ub, h]), big)
        x, y, failure = self._update_and_solve(px, ax, c, low, up)
        if failure is not None:
            return None, failure
        # H, c, lb, ub as for polish_box (the IK's buffer views); the rows come from the limits: one
        # compiled signature whatever their layout
        G, h = np.ascontiguousarray(G, dtype=float), np.ascontiguousarray(h, dtype=float)
        if self.polish and polish_general(H, c, lb, ub, G, h, x, y, self._x):
            self.polished += 1
            return self._x.copy(), "solved"  # a new array: the next solve reuses self._x
        return x, "solved"

    def _update_and_solve(self, px, ax, c, low, up):
        """Update the workspace (cost values ``px``, constraint values ``ax`` or None to keep them, the
        vectors) and solve: ``(x, y, None)``, or ``(None, None, why)`` with the workspace marked stale.

        The bounds must be within OSQP's infinity (1e30): the compiled binding, unlike the wrapper's
        ``update()``, takes them as given, and an infinite bound stalls its iterations (status 7).
        """
        raw = self._raw
        if raw is not None:  # the binding behind osqp.OSQP
            if raw.update_data_mat(P_x=px, P_i=None, A_x=ax, A_i=None):
                self._stale = True
                return None, None, "OSQP refused the update (a matrix not finite, or not PSD)"
            raw.update_data_vec(q=c, l=low, u=up)
            raw.solve()
            status = int(raw.info.status_val)
            sol = raw.solution
            x, y = sol.x, sol.y
        else:
            try:
                if ax is None:
                    self._solver.update(Px=px, q=c, l=low, u=up)
                else:
                    self._solver.update(Px=px, Ax=ax, q=c, l=low, u=up)
            except (ValueError, RuntimeError) as exc:
                self._stale = True
                return None, None, f"OSQP refused the update: {exc}"
            res = self._solver.solve(raise_error=False)
            status = int(res.info.status_val)
            x, y = res.x, res.y
        if status not in self._ok:
            self._stale = True
            return None, None, f"OSQP status {status}"
        return x, y, None


def _check_setting_names(solver: str, options: dict[str, Any], accepted: set[str]) -> None:
    """Refuse ``solver_options`` names the backend does not know, listing the ones it does."""
    unknown = sorted(k for k in options if k not in accepted)
    if unknown:
        raise InputError(
            f"unknown {solver} setting(s) {', '.join(map(repr, unknown))} in solver_options; {solver} "
            f"accepts: {', '.join(sorted(accepted))}",
            item=f"solver_options[{unknown[0]!r}]",
        )


def _osqp_setting_names() -> set[str]:
    """Names OSQP's ``setup`` accepts (its settings struct, plus the wrapper's own), and ``polish``."""
    import osqp

    ext = osqp.OSQP().ext
    names = {k for k in ext.OSQPSettings.__dict__ if not k.startswith("_")}
    return names | {"solver_type", "cg_preconditioner", "warm_start", "polish"}


class DAQPBackend:
    """DAQP's reusable workspace (``daqp.Model``): variable bounds, and general rows when given (a new
    workspace when their number changes)."""

    name = "daqp"

    def __init__(self, n: int, options: dict[str, Any]) -> None:
        import daqp

        self._daqp = daqp
        self._n = n
        self._settings: dict[str, Any] | None = None
        self._model = self._setup(0)
        if options:
            known = self._model.settings
            _check_setting_names("DAQP", options, set(known))
            self._settings = {**known, **options}
            self._model.settings = self._settings

    def _setup(self, m: int):
        n = self._n
        model = self._daqp.Model()
        model.setup(np.eye(n), np.zeros(n), np.zeros((m, n)), np.ones(n + m), -np.ones(n + m))
        if self._settings is not None:
            model.settings = self._settings
        self._m = m
        return model

    def reset(self) -> None:
        """Nothing to forget: DAQP keeps no state between solves that a failure could spoil."""

    def solve(self, H, c, lb, ub, G=None, h=None):
        m = 0 if G is None else G.shape[0]
        if m != self._m:
            self._model = self._setup(m)
        model = self._model
        if m:
            model.update(H=H, f=c, A=G, bupper=np.concatenate([ub, h]),
                         blower=np.concatenate([lb, np.full(m, -1e30)]))  # fmt: skip
        else:
            model.update(H=H, f=c, bupper=ub, blower=lb)
        x, _, flag, _ = model.solve()
        if flag < 1:
            return None, f"exitflag {flag}"
        return x, "solved"


class QuadprogBackend:
    """quadprog's Goldfarb-Idnani dual active set: bounds as ``C^T x >= b`` with ``C = [I, -I, -G^T]``."""

    name = "quadprog"

    def __init__(self, n: int, options: dict[str, Any]) -> None:
        import quadprog

        if options:
            raise InputError("quadprog takes no solver_options", item="solver_options")
        self._solve = quadprog.solve_qp
        self._C = np.hstack([np.eye(n), -np.eye(n)])
        self._b = np.empty(2 * n)
        self._n = n

    def reset(self) -> None:
        """Nothing to forget: quadprog is stateless."""

    def solve(self, H, c, lb, ub, G=None, h=None):
        n = self._n
        b = self._b
        b[:n] = lb
        b[n:] = -ub
        C, bb = self._C, b
        if G is not None and G.shape[0]:
            C = np.hstack([C, -G.T])
            bb = np.concatenate([b, -h])
        keep = np.isfinite(bb)
        if not keep.all():
            C, bb = C[:, keep], bb[keep]
        try:
            x = self._solve(H, -c, C, bb, 0)[0]
        except ValueError as exc:
            return None, str(exc)
        return x, "solved"


class QpsolversBackend:
    """Any ``qpsolvers`` backend through ``qpsolvers.solve_problem`` (rebuilt each call).

    OSQP on this path gets ``eps_abs = 1e-9, eps_rel = 1e-6`` unless ``solver_options`` say otherwise
    (qpsolvers' defaults are looser than a 1 ms step of joint motion needs). The ``solver_options`` are
    passed to ``qpsolvers.solve_problem`` unchecked: the settings of these backends cannot be listed
    here, so a misspelt one either is ignored by the backend or makes every solve fail (reported as a
    failed solve, with the backend's message in :attr:`DifferentialIK.last_status`).
    """

    _defaults: dict[str, dict[str, Any]] = {"osqp": {"eps_abs": 1e-9, "eps_rel": 1e-6}}  # noqa: RUF012

    def __init__(self, name: str, n: int, options: dict[str, Any]) -> None:
        self.name = name
        self._options = {**self._defaults.get(name, {}), **options}

    def reset(self) -> None:
        """Nothing to forget: the problem is handed to ``qpsolvers`` afresh at each call."""

    def solve(self, H, c, lb, ub, G=None, h=None):
        import warnings

        import qpsolvers
        from qpsolvers.warnings import SparseConversionWarning

        problem = qpsolvers.Problem(P=H.copy(), q=c.copy(), lb=lb.copy(), ub=ub.copy(),
                                    G=None if G is None else G.copy(), h=None if h is None else h.copy())
        with warnings.catch_warnings():
            # the dense P built for inspection, converted by qpsolvers for sparse backends; and
            # warnings that backends raise about their own future defaults
            warnings.simplefilter("ignore", SparseConversionWarning)
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            try:
                sol = qpsolvers.solve_problem(problem, solver=self.name, **self._options)
            except Exception as exc:  # a backend failing in its own way: reported as a failed solve
                return None, f"{type(exc).__name__}: {exc}"
        if not sol.found or sol.x is None:
            return None, "not found"
        return sol.x, "solved"


_DIRECT = {"osqp": OSQPBackend, "daqp": DAQPBackend, "quadprog": QuadprogBackend}


def make_backend(name: str, n: int, options: dict[str, Any] | None = None, *, direct: bool = True):
    """A QP backend for ``n`` variables; ``direct=False`` forces the generic ``qpsolvers`` path.

    Raises:
        InputError: ``name`` is not an installed ``qpsolvers`` backend (lists the installed ones).
    """
    key = str(name).lower()
    if not installed(key):
        import qpsolvers

        raise InputError(
            f"unknown or uninstalled QP solver '{name}'; installed qpsolvers backends: "
            f"{', '.join(sorted(qpsolvers.available_solvers))} (or '{BOX}', the compiled box-QP solver, "
            "the default)",
            item="solver",
        )
    opts = dict(options or {})
    if direct and key in _DIRECT:
        return _DIRECT[key](n, opts)
    return QpsolversBackend(key, n, opts)


def solve_with_rows(
    H: np.ndarray,
    c: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    *,
    slack_weight: float = 1e6,
) -> tuple[np.ndarray | None, bool]:
    """``min 1/2 v^T H v + c^T v`` s.t. ``lb <= v <= ub``, ``G v <= h`` with DAQP; if that is infeasible
    (a pair already inside ``d_s`` while the acceleration box forbids pushing it out at once), the rows
    are relaxed by one slack ``s >= 0`` (``G v - s <= h``, cost ``slack_weight/2 s^2``), which is always
    feasible since the box is never empty.

    Returns:
        ``(v, relaxed)``: the command [rad/s] (None if even the relaxed QP failed) and whether the slack
        was used.
    """
    import daqp

    n = H.shape[0]
    m = G.shape[0]
    sense = np.zeros(n + m, dtype=np.int32)
    x, _, flag, _ = daqp.solve(
        H, c, G, np.concatenate([ub, h]), np.concatenate([lb, np.full(m, -1e30)]), sense
    )
    if flag >= 1 and np.all(np.isfinite(x)):
        return np.asarray(x), False
    H2 = np.zeros((n + 1, n + 1))
    H2[:n, :n] = H
    H2[n, n] = slack_weight
    c2 = np.append(c, 0.0)
    G2 = np.hstack([G, -np.ones((m, 1))])
    x, _, flag, _ = daqp.solve(
        H2,
        c2,
        G2,
        np.concatenate([ub, [1e30], h]),
        np.concatenate([lb, [0.0], np.full(m, -1e30)]),
        np.zeros(n + 1 + m, np.int32),
    )
    if flag >= 1 and np.all(np.isfinite(x)):
        return np.asarray(x[:n]), True
    return None, True
