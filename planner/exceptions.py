"""Exceptions raised by planner.

Every error the package raises on purpose derives from :class:`PlannerError`, so a
caller can catch the library's failures in one place. Leaves carry the data a caller
needs to react (the offending argument and value, a solver's name and status).
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "ClosedFormDomainError",
    "InputError",
    "LoadNotHeldError",
    "PlannerError",
    "PlanningError",
    "RenderingUnavailableError",
    "SolverError",
    "UnitWarning",
    "UnknownNameError",
    "UnreachableGoalError",
]


class UnitWarning(UserWarning):
    """A value given without a unit is implausible in SI (e.g. an object 25 m across, where
    25 mm was meant): it is used as given, and the warning says what was read."""


class PlannerError(Exception):
    """Base class of every error raised on purpose by planner."""


class InputError(PlannerError, ValueError):
    """An argument is outside what a function accepts.

    Attributes:
        argument: Name of the offending argument.
        value: The value (or a short description of it, e.g. its shape).
        allowed: What would have been accepted.
    """

    def __init__(self, argument: str, value: Any, allowed: str) -> None:
        self.argument = argument
        self.value = value
        self.allowed = allowed
        super().__init__(f"{argument}={_short(value)} is not allowed: expected {allowed}")


class UnknownNameError(InputError):
    """A name (solver, problem, parameter) is not one of the valid ones."""

    def __init__(self, argument: str, value: str, valid: list[str] | tuple[str, ...]) -> None:
        self.valid = tuple(sorted(valid))
        super().__init__(argument, value, "one of " + ", ".join(repr(v) for v in self.valid))


class ClosedFormDomainError(InputError):
    """A closed form is undefined for the given parameters (e.g. a negative discriminant).

    Attributes:
        where: The step or state at which the closed form broke down.
    """

    def __init__(self, argument: str, value: Any, allowed: str, where: str) -> None:
        self.where = where
        super().__init__(argument, value, allowed)
        self.args = (f"{self.args[0]} ({where})",)


class SolverError(PlannerError):
    """A numerical solver failed; the result is not a solution.

    Attributes:
        solver: Backend name.
        status: The backend's own status (string or code), if it reported one.
    """

    def __init__(self, solver: str, status: Any, message: str) -> None:
        self.solver = solver
        self.status = status
        super().__init__(f"solver {solver!r} failed (status: {status}): {message}")


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


class LoadNotHeldError(PlannerError):
    """The contacts cannot hold the external load quasistatically: the object would accelerate.

    Attributes:
        where: The instant (time, step) at which it happened, if known.
        contacts: Indices of the contacts that slide in the runaway motion.
        direction: The object twist direction along which dissipation cannot balance the load.
    """

    def __init__(
        self,
        message: str,
        *,
        where: str = "",
        contacts: tuple[int, ...] = (),
        direction: Any = None,
    ) -> None:
        self.where = where
        self.contacts = contacts
        self.direction = direction
        self.message = message
        text = message if not where else f"{message} ({where})"
        super().__init__(text)

    def at(self, t: float) -> LoadNotHeldError:
        """The same failure, located at the time ``t`` [s] of a motion."""
        return LoadNotHeldError(
            self.message, where=f"t = {t:.6g} s", contacts=self.contacts, direction=self.direction
        )


class PlanningError(PlannerError):
    """No plan: the solver failed, the goal is unreachable, or the plan failed verification.

    Attributes:
        status: The solver's status.
        worst_violation: The largest constraint violation at the solver's last point.
        worst_constraint: Which constraint that is.
    """

    def __init__(
        self,
        message: str,
        *,
        status: str = "",
        worst_violation: float = float("nan"),
        worst_constraint: str = "",
    ) -> None:
        self.status = status
        self.worst_violation = worst_violation
        self.worst_constraint = worst_constraint
        super().__init__(
            f"{message} (solver status: {status}; worst violation "
            f"{worst_violation:.3g} in {worst_constraint})"
        )


class UnreachableGoalError(PlanningError):
    """A goal no motion of the grasp can reach, refused before any solve.

    Attributes:
        reason: Why, with the number that shows it.
        remedy: What would make such a goal reachable.
    """

    def __init__(self, reason: str, remedy: str) -> None:
        self.reason, self.remedy = reason, remedy
        self.status, self.worst_violation, self.worst_constraint = "not solved", 0.0, ""
        PlannerError.__init__(self, f"the goal cannot be reached: {reason}; {remedy}")


class RenderingUnavailableError(PlannerError):
    """No offscreen OpenGL context could be made on this machine (see
    :mod:`planner.mujoco_render`)."""
