"""planner: dexterous sliding manipulation with soft robot fingertips.

What a user needs is here, at the top level (SI units throughout: m, N, N·m, s, rad):

- **Grasps**: a planar object (:class:`PlanarGrasp`: a :class:`Rectangle`, :class:`Disc`,
  :class:`Ellipse` or :class:`ConvexPolygon` under fingers, :class:`Finger`, moving by
  :class:`FingertipMotion`, on a :class:`Support`) or a solid (:class:`SpatialGrasp`: a
  :class:`Sphere`, :class:`Ellipsoid`, :class:`Superellipsoid` or :class:`ImplicitSolid`
  under :class:`SpatialFinger` fingers, on a :class:`SpatialSupport`); grasp files by
  :func:`load_grasp` / :func:`save_grasp`.
- **Simulation**: :func:`simulate` for either kind of grasp (:func:`simulate_grasp`,
  :func:`simulate_spatial_grasp`), the thesis' problems (:func:`simulate_card`,
  :func:`simulate_planar_motion`, :func:`simulate_hemi_ellipsoid`); one instant by
  :func:`solve_instant` of a :class:`MotionInstant`; the results :class:`PlanarTrajectory`
  and :class:`SpatialGraspTrajectory`.
- **Planning**: :class:`Planner` plans any planar grasp, and any spatial grasp on a
  support, to a :class:`~planner.grasp_planner.Goal` (refusing an unreachable one with
  :class:`UnreachableGoalError`); :class:`CardPlanner` and :class:`HemiEllipsoidPlanner`
  plan the thesis' set-ups. Each returns a verified :class:`Plan`, :class:`SpatialGraspPlan`
  or :class:`SpatialPlan`; :func:`load_plan` reads any of them back.
- **The pieces**: soft-finger limit surfaces (:class:`EllipticLimitSurface`,
  :class:`PowerLawPressure`), contact kinematics (:func:`planar_grasp_jacobian`,
  :func:`spatial_grasp_jacobian`, :func:`contact_frame`), the rigid-body / non-rigid-body
  decomposition as a weighted QP (:func:`project`, :func:`solve_decomposition`).
- **Errors**: every one derives from :class:`PlannerError` (:mod:`planner.exceptions`).

The closed forms of Xue (1994), as printed, are in :mod:`planner.thesis`; figures in
:mod:`planner.plotting`, MuJoCo replays in :mod:`planner.mujoco_replay` (neither is imported
here: ``import planner`` loads neither matplotlib nor MuJoCo).
"""

# `planner.simulate` is the function below, not the module planner/simulate.py: the module is
# imported (and bound to that name) before the function rebinds it; `from planner.simulate
# import simulate_card` still reads the module.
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
    LoadNotHeldError,
    PlannerError,
    PlanningError,
    RenderingUnavailableError,
    SolverError,
    UnitWarning,
    UnknownNameError,
    UnreachableGoalError,
)
from .friction import ContactState, EllipticLimitSurface, LimitSurface, PowerLawPressure
from .grasp import Finger, FingertipMotion, PlanarGrasp, Support
from .grasp_file import load_grasp, save_grasp
from .grasp_planner import Goal, Planner
from .kinematics import (
    contact_frame,
    contact_weights,
    planar_grasp_jacobian,
    spatial_grasp_jacobian,
)
from .plan import Plan, load_plan
from .planning import CardPlanner
from .qp import available_qp_solvers
from .quasistatic import InstantSolution, MotionInstant, solve_instant
from .shapes import ConvexPolygon, Disc, Ellipse, Rectangle
from .simulate import simulate_card, simulate_planar_motion
from .simulate_grasp import simulate_grasp
from .simulate_spatial import simulate_spatial_grasp
from .simulation import simulate
from .solids import ImplicitSolid, Sphere, Superellipsoid
from .spatial import simulate_hemi_ellipsoid
from .spatial_grasp import SpatialFinger, SpatialGrasp, SpatialSupport
from .spatial_grasp_plan import SpatialGraspPlan
from .spatial_plan import SpatialPlan
from .spatial_planning import HemiEllipsoidPlanner
from .spatial_trajectory import SpatialGraspTrajectory
from .surfaces import Ellipsoid
from .trajectory import PlanarTrajectory

__version__ = "0.1.0"

_ensure_problems_package()

__all__ = [
    "CardPlanner",
    "ClosedFormDomainError",
    "ContactState",
    "ConvexPolygon",
    "Decomposition",
    "Disc",
    "Ellipse",
    "Ellipsoid",
    "EllipticLimitSurface",
    "Finger",
    "FingertipMotion",
    "Goal",
    "HemiEllipsoidPlanner",
    "ImplicitSolid",
    "InputError",
    "InstantSolution",
    "LimitSurface",
    "LoadNotHeldError",
    "MotionInstant",
    "Plan",
    "PlanarGrasp",
    "PlanarTrajectory",
    "Planner",
    "PlannerError",
    "PlanningError",
    "PowerLawPressure",
    "Rectangle",
    "RenderingUnavailableError",
    "SolverError",
    "SpatialFinger",
    "SpatialGrasp",
    "SpatialGraspPlan",
    "SpatialGraspTrajectory",
    "SpatialPlan",
    "SpatialSupport",
    "Sphere",
    "Superellipsoid",
    "Support",
    "UnitWarning",
    "UnknownNameError",
    "UnreachableGoalError",
    "__version__",
    "available_qp_solvers",
    "build_decomposition_qp",
    "contact_frame",
    "contact_weights",
    "load_grasp",
    "load_plan",
    "pinned_point_constraint",
    "planar_grasp_jacobian",
    "project",
    "project_batch",
    "save_grasp",
    "simulate",
    "simulate_card",
    "simulate_grasp",
    "simulate_hemi_ellipsoid",
    "simulate_planar_motion",
    "simulate_spatial_grasp",
    "solve_decomposition",
    "solve_instant",
    "spatial_grasp_jacobian",
]
