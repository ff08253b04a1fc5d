"""planner: dexterous sliding manipulation with soft robot fingertips.

Soft-finger limit surfaces and the flow rule (:mod:`planner.friction`), contact kinematics
(:mod:`planner.kinematics`, :mod:`planner.surfaces`), the rigid-body / non-rigid-body
decomposition as a weighted QP (:mod:`planner.decomposition`, :mod:`planner.qp`), and the
closed forms of Xue (1994) as printed (:mod:`planner.thesis`).
"""

from ._layout import ensure_problems_package as _ensure_problems_package
from .decomposition import (
    Decomposition,
    build_decomposition_qp,
    pinned_point_constraint,
    project,
    project_batch,
    solve_decomposition,
)
from .exceptions import (
    ClosedFormDomainError,
    InputError,
    PlannerError,
    SolverError,
    UnknownNameError,
)
from .friction import ContactState, EllipticLimitSurface, LimitSurface, PowerLawPressure
from .kinematics import (
    contact_frame,
    contact_weights,
    planar_grasp_jacobian,
    spatial_grasp_jacobian,
)
from .qp import available_qp_solvers
from .surfaces import Ellipsoid

__version__ = "0.1.0"

_ensure_problems_package()

__all__ = [
    "ClosedFormDomainError",
    "ContactState",
    "Decomposition",
    "Ellipsoid",
    "EllipticLimitSurface",
    "InputError",
    "LimitSurface",
    "PlannerError",
    "PowerLawPressure",
    "SolverError",
    "UnknownNameError",
    "__version__",
    "available_qp_solvers",
    "build_decomposition_qp",
    "contact_frame",
    "contact_weights",
    "pinned_point_constraint",
    "planar_grasp_jacobian",
    "project",
    "project_batch",
    "solve_decomposition",
    "spatial_grasp_jacobian",
]
