"""Methods of the per-step RB/NRB QP benchmark: each a way to solve the QP of a set.

Every installed qpsolvers backend at the tight settings of :mod:`planner.qp` (OSQP also at
its own defaults), the library's :func:`~planner.decomposition.solve_decomposition`, a
persistent OSQP workspace, CasADi's ``conic`` plugins through ``Function.buffer()`` (probed
in a subprocess first: ``hpipm`` segfaults on this QP), and the closed forms.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import qpsolvers
from numpy.typing import NDArray

from .. import batch_kernel
from ..decomposition import project, project_batch
from ..decomposition import solve_decomposition as _solve_decomposition
from ..qp import TIGHT_QP_SETTINGS, _as_sparse, available_qp_solvers, sparse_backends
from .qp_sets import QPSet

__all__ = ["CASADI_PLUGINS", "Prepared", "QPMethod", "default_methods", "probe_casadi"]

CASADI_PLUGINS: dict[str, dict[str, Any]] = {
    "qrqp": {
        "print_iter": False,
        "print_header": False,
        "print_info": False,
        "constr_viol_tol": 1e-12,
        "dual_inf_tol": 1e-12,
    },
    "osqp": {"osqp": {"verbose": False, **TIGHT_QP_SETTINGS["osqp"]}},
    "hpipm": {},
    "qpoases": {"printLevel": "none"},
    "daqp": {},
    "proxqp": {"proxqp": {"eps_abs": 1e-12}},
}
"""CasADi ``conic`` plugins tried, with their options (tight where the plugin takes them)."""


@dataclass(frozen=True)
class Prepared:
    """A method made ready for one set (set-up done, nothing timed yet).

    ``call(i)`` solves instance ``i`` (``call(-1)`` solves the whole set at once if
    ``batched``) and is what is timed; ``outcome(i, ret)`` turns the last return value
    into instance ``i``'s object twist, or ``None`` when the method reports no solution.
    """

    call: Callable[[int], Any]
    outcome: Callable[[int, Any], NDArray[np.float64] | None]
    batched: bool = False


@dataclass(frozen=True)
class QPMethod:
    """A way to solve the RB/NRB QP.

    Attributes:
        name: Method name in the results (``"qpsolvers:osqp"``, ``"casadi:qrqp"``, ...).
        settings: Settings label (``"tight"``, ``"default"``, ``"exact"``).
        prepare: Sets the method up for a set (outside the timing).
        bounded: Whether it applies to bounded sets (the closed forms do not).
        stateful: Consecutive calls share state (a warm-started workspace): timed one call
            at a time, in instance order.
        probe: ``("module:function", args)`` run as ``function(data_path, *args)`` in a
            subprocess before the method runs in-process; a crash or an exception there
            marks the method failed everywhere. ``data_path`` is an ``.npz`` with the first
            instance of each set (:func:`_probe_data`).
        note: One line for the report: what the method is.
        options: The backend options it runs with, as text for the report.
    """

    name: str
    settings: str
    prepare: Callable[[QPSet], Prepared]
    bounded: bool = True
    stateful: bool = False
    probe: tuple[str, tuple[Any, ...]] | None = None
    note: str = ""
    options: str = ""

    @property
    def label(self) -> str:
        """``name [settings]``."""
        return f"{self.name} [{self.settings}]"


def default_methods() -> list[QPMethod]:
    """Every method available here (installed qpsolvers backends, CasADi plugins, ...)."""
    methods = [
        QPMethod(
            f"qpsolvers:{s}",
            "tight",
            _qpsolvers_method(s, TIGHT_QP_SETTINGS.get(s, {})),
            note="qpsolvers.solve_problem on the prebuilt Problem, planner.qp tight settings",
            options=_options_text(TIGHT_QP_SETTINGS.get(s)),
        )
        for s in available_qp_solvers()
    ]
    if "osqp" in available_qp_solvers():
        methods.append(
            QPMethod(
                "qpsolvers:osqp",
                "default",
                _qpsolvers_method("osqp", {}),
                note="OSQP's own defaults (eps_abs = eps_rel = 1e-3, no polish)",
                options="none (OSQP defaults)",
            )
        )
        methods.append(
            QPMethod(
                "osqp:workspace",
                "tight",
                _osqp_workspace,
                stateful=True,
                options=_options_text(TIGHT_QP_SETTINGS["osqp"]),
                note="osqp.OSQP set up once per set, update(Px, q, l, u) and warm start per "
                "instance",
            )
        )
    methods.append(
        QPMethod(
            "planner:solve_decomposition",
            "tight",
            _library_qp,
            note="the library's one-instance QP path from (J, v, W): build, OSQP, KKT check",
            options=_options_text(TIGHT_QP_SETTINGS["osqp"]),
        )
    )
    import casadi as ca

    for plugin in CASADI_PLUGINS:
        if ca.has_conic(plugin):
            methods.append(
                QPMethod(
                    f"casadi:{plugin}",
                    "tight" if plugin in ("qrqp", "osqp", "proxqp") else "default",
                    _casadi_method(plugin),
                    probe=("planner.bench.qp_methods:probe_casadi", (plugin,)),
                    note="casadi.conic through Function.buffer() (probed in a subprocess)",
                    options=_options_text(CASADI_PLUGINS[plugin]),
                )
            )
    methods += [
        QPMethod(
            "planner:project",
            "exact",
            _closed_form,
            bounded=False,
            note="closed form from (J, v, W), one instance per call",
        ),
        QPMethod(
            "planner:project_batch",
            "exact",
            _closed_form_batch,
            note="every instance of a set at once (grouped by finger count): closed form "
            f"({_batch_solver()} unbounded), with bounds a batched active-set solve, "
            "KKT-checked; time = total / instances",
        ),
    ]
    return methods


def _options_text(options: dict[str, Any] | None) -> str:
    """Options as ``key=value`` text (``none (backend defaults)`` when there are none)."""
    if not options:
        return "none (backend defaults)"
    return ", ".join(f"{k}={v!r}" for k, v in options.items())


def _qpsolvers_method(solver: str, options: dict[str, Any]) -> Callable[[QPSet], Prepared]:
    """``qpsolvers.solve_problem`` on a problem prepared as :func:`planner.qp.solve_qp_problem`
    would prepare it (sparse matrices for sparse backends, a vacuous row for Clarabel),
    outside the timing; the status is the backend's, judged later."""

    def prepare(qpset: QPSet) -> Prepared:
        problems = []
        for inst in qpset.instances:
            p = inst.problem
            if solver == "clarabel" and all(m is None for m in (p.G, p.A, p.lb, p.ub)):
                p = qpsolvers.Problem(p.P, p.q, np.zeros((1, p.q.size)), np.ones(1))
            problems.append(_as_sparse(p) if solver in sparse_backends() else p)
        opts = dict(options)
        if solver == "osqp" and not qpset.bounded and "polish" in opts:
            opts["polish"] = False  # nothing to polish against (as planner.qp does)

        def call(i: int) -> qpsolvers.Solution:
            return qpsolvers.solve_problem(problems[i], solver=solver, **opts)

        def outcome(i: int, sol: qpsolvers.Solution) -> NDArray[np.float64] | None:
            return None if not sol.found or sol.x is None else np.asarray(sol.x, dtype=float)

        return Prepared(call, outcome)

    return prepare


def _library_qp(qpset: QPSet) -> Prepared:
    inst = qpset.instances

    def call(i: int) -> NDArray[np.float64]:
        d = inst[i]
        return _solve_decomposition(d.jacobian, d.twists, d.weights, lb=d.lb, ub=d.ub).object_twist

    return Prepared(call, lambda i, x: x)


def _osqp_workspace(qpset: QPSet) -> Prepared:
    """One ``osqp.OSQP`` per set on the dense upper triangle of ``P`` and ``A = I``."""
    import osqp
    import scipy.sparse as sp

    k = qpset.k
    rows, cols = np.triu_indices(k)
    order = np.lexsort((rows, cols))  # CSC order of the upper triangle: by column, then row
    rows, cols = rows[order], cols[order]
    data = [
        (
            np.asarray(d.problem.P)[rows, cols],
            np.asarray(d.problem.q, dtype=float),
            np.full(k, -np.inf) if d.lb is None else d.lb,
            np.full(k, np.inf) if d.ub is None else d.ub,
        )
        for d in qpset.instances
    ]
    P0, q0, l0, u0 = data[0]
    settings = dict(TIGHT_QP_SETTINGS["osqp"], verbose=False)
    settings["polish"] = qpset.bounded
    solver = osqp.OSQP()
    solver.setup(
        P=sp.csc_matrix((P0, (rows, cols)), shape=(k, k)),
        q=q0,
        A=sp.identity(k, format="csc"),
        l=l0,
        u=u0,
        **settings,
    )
    solved = {"solved", "solved inaccurate"}

    def call(i: int) -> Any:
        Px, q, lo, up = data[i]
        solver.update(q=q, Px=Px, l=lo, u=up)
        return solver.solve()

    def outcome(i: int, res: Any) -> NDArray[np.float64] | None:
        return np.array(res.x, dtype=float) if str(res.info.status) in solved else None

    return Prepared(call, outcome)


class _ConicBuffer:
    """A CasADi ``conic`` for ``k`` unknowns, called through ``Function.buffer()``."""

    def __init__(self, plugin: str, k: int) -> None:
        import casadi as ca

        options = {"error_on_fail": False, **CASADI_PLUGINS[plugin]}
        self.function = ca.conic(
            "rbnrb", plugin, {"h": ca.Sparsity.dense(k, k), "a": ca.Sparsity(0, k)}, options
        )
        f = self.function
        # casadi's stubs ask for a byte count its wrapper refuses: bind memoryviews untyped.
        buffer: Any
        buffer, self.evaluate = f.buffer()
        self.buffer = buffer
        self.args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self.res = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        for i, a in enumerate(self.args):
            buffer.set_arg(i, memoryview(a))  # type: ignore[arg-type]
        for i, r in enumerate(self.res):
            buffer.set_res(i, memoryview(r))  # type: ignore[arg-type]
        self.h, self.g = self.args[f.index_in("h")], self.args[f.index_in("g")]
        self.lbx, self.ubx = self.args[f.index_in("lbx")], self.args[f.index_in("ubx")]
        self.x = self.res[f.index_out("x")]

    def solve(self, h: NDArray[np.float64], g: NDArray[np.float64], lo: Any, up: Any) -> None:
        self.h[:] = h
        self.g[:] = g
        self.lbx[:] = lo
        self.ubx[:] = up
        self.evaluate()

    def result(self) -> NDArray[np.float64] | None:
        if self.buffer.ret() != 0 or not self.buffer.stats().get("success", False):
            return None
        return self.x.copy()


def _conic_data(qpset: QPSet) -> list[tuple[NDArray[np.float64], NDArray[np.float64], Any, Any]]:
    return [
        (
            np.asarray(d.problem.P).ravel(order="F"),
            np.asarray(d.problem.q, dtype=float),
            -np.inf if d.lb is None else d.lb,
            np.inf if d.ub is None else d.ub,
        )
        for d in qpset.instances
    ]


def _casadi_method(plugin: str) -> Callable[[QPSet], Prepared]:
    def prepare(qpset: QPSet) -> Prepared:
        conic = _ConicBuffer(plugin, qpset.k)
        data = _conic_data(qpset)
        return Prepared(lambda i: conic.solve(*data[i]), lambda i, _: conic.result())

    return prepare


def probe_casadi(data_path: str, plugin: str) -> None:
    """Subprocess probe: build and call ``plugin`` on the first instance of every set."""
    with np.load(data_path) as data:
        for name in data["names"]:
            conic = _ConicBuffer(plugin, int(data[f"{name}:q"].size))
            conic.solve(
                data[f"{name}:P"].ravel(order="F"),
                data[f"{name}:q"],
                data[f"{name}:lb"],
                data[f"{name}:ub"],
            )
            conic.result()


def _closed_form(qpset: QPSet) -> Prepared:
    inst = qpset.instances

    def call(i: int) -> NDArray[np.float64]:
        return project(inst[i].jacobian, inst[i].twists, inst[i].weights).object_twist

    return Prepared(call, lambda i, x: x)


def _batch_solver() -> str:
    """What solves ``project_batch``'s unbounded stacks on this machine."""
    return "a compiled C loop" if batch_kernel.available() is not None else "numpy"


def _closed_form_batch(qpset: QPSet) -> Prepared:
    """:func:`project_batch` on each group of same-size instances (one stack per group)."""
    groups: dict[int, list[int]] = {}
    for i, d in enumerate(qpset.instances):
        groups.setdefault(d.twists.size, []).append(i)

    def bounds(idx: list[int], name: str) -> NDArray[np.float64] | None:
        values = [getattr(qpset.instances[i], name) for i in idx]
        return None if values[0] is None else np.stack(values)

    stacks = [
        (
            idx,
            np.stack([qpset.instances[i].jacobian for i in idx]),
            np.stack([qpset.instances[i].twists for i in idx]),
            np.stack([qpset.instances[i].weights for i in idx]),
            bounds(idx, "lb"),
            bounds(idx, "ub"),
        )
        for idx in groups.values()
    ]
    k = qpset.k

    def call(_: int) -> NDArray[np.float64]:
        out = np.empty((len(qpset.instances), k))
        for idx, J, v, W, lb, ub in stacks:
            out[idx] = project_batch(J, v, W, lb=lb, ub=ub).object_twist
        return out

    return Prepared(call, lambda i, x: x[i], batched=True)
