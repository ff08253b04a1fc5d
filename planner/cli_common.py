"""What every ``planner`` command shares: its option vocabulary, output files, words.

One meaning per option name, across commands:

- ``-o/--output FILE``: the command's result, in the format its suffix names (a
  trajectory ``.csv``/``.json``, a plan ``.json``, a replay ``.csv``, a model ``.xml``, a
  figure ``.png``/``.pdf``/``.svg``); repeatable where a result has several formats; without
  it nothing is written (a dry run);
- ``--plot FILE``: a summary figure (``.png``/``.pdf``/``.svg``);
- ``--animate FILE``: an animation (``.gif``);
- ``--set NAME=VALUE``: a parameter, with its unit (:mod:`planner.cli_params`);
- ``-q/--quiet``, ``-v/--verbose``: less or more on standard error.

Old spellings (``--csv``, ``--json``, ``--out``, ``--video``, ``--knots``, a positional
model file) still work for one release; each says so on standard error when the command
ends (an error stays one line).
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import InputError

__all__ = [
    "FIGURE",
    "GIF",
    "DeprecatedOptionWarning",
    "Parser",
    "add_animation",
    "add_outputs",
    "add_plot",
    "add_verbosity",
    "check_file",
    "check_writable",
    "deg",
    "deprecated",
    "intervals_text",
    "log",
    "outputs",
    "solver_line",
    "spelling",
    "status_words",
    "wrote",
]

log = logging.getLogger("planner.cli")

#: Suffixes of a figure, and the formats they name.
FIGURE = {".png": "png", ".pdf": "pdf", ".svg": "svg"}
GIF = {".gif": "gif"}


class DeprecatedOptionWarning(DeprecationWarning):
    """An option's old spelling was used: it works for one more release."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose ``--help`` epilog may be made when asked for
    (``epilog_factory``: it imports the problems it describes) and keeps its line breaks."""

    def __init__(self, *args: Any, epilog_factory: Callable[[], str] | None = None, **kw: Any):
        kw.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kw)
        self.epilog_factory = epilog_factory

    def format_help(self) -> str:
        if self.epilog_factory is not None:
            self.epilog = self.epilog_factory()
        return super().format_help()


def add_verbosity(parser: argparse.ArgumentParser, *, top: bool = False) -> None:
    """``-q/--quiet`` and ``-v/--verbose`` (counted); below the top parser they keep what
    the top one read unless given again."""
    default: Any = 0 if top else argparse.SUPPRESS
    parser.add_argument(
        "-q",
        "--quiet",
        action="count",
        default=default,
        help="say less on standard error: no progress (-qq: errors only)",
    )
    parser.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=default,
        help="say more on standard error (the solvers' stages and statuses)",
    )


def _note(namespace: argparse.Namespace, old: str, use: str) -> None:
    message = f"{old} is deprecated and goes in the next release: use {use}"
    namespace._deprecated = [*getattr(namespace, "_deprecated", []), message]


class _Output(argparse.Action):
    """Appends ``(path, format or None, spelling)`` to ``dest``."""

    def __init__(self, *args: Any, fmt: str | None = None, use: str = "", **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.fmt, self.use = fmt, use

    def __call__(self, parser: Any, namespace: Any, values: Any, option: Any = None) -> None:
        entries = list(getattr(namespace, self.dest, None) or [])
        entries.append((str(values), self.fmt, option or self.dest))
        setattr(namespace, self.dest, entries)
        if self.use:
            _note(namespace, str(option), self.use)


class _Deprecated(argparse.Action):
    """An old spelling of another option: stores to its ``dest`` and notes the spelling."""

    def __init__(self, *args: Any, use: str, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.use = use

    def __call__(self, parser: Any, namespace: Any, values: Any, option: Any = None) -> None:
        setattr(namespace, self.dest, values)
        spelled = dict(getattr(namespace, "_spelling", {}))
        spelled[self.dest] = str(option)
        namespace._spelling = spelled
        _note(namespace, str(option), self.use)


def deprecated(
    parser: argparse.ArgumentParser,
    old: str,
    dest: str,
    use: str,
    **kw: Any,
) -> None:
    """``old``, an undocumented old spelling of the option whose value goes to ``dest``."""
    parser.add_argument(old, dest=dest, action=_Deprecated, use=use, help=argparse.SUPPRESS, **kw)


def add_outputs(
    parser: argparse.ArgumentParser,
    what: str,
    *,
    old: Mapping[str, str | None] | None = None,
    metavar: str = "FILE",
) -> None:
    """``-o/--output FILE`` (repeatable) into ``args.outputs``, and its old spellings
    (``old``: option → the format it wrote, ``None``: from the suffix)."""
    parser.add_argument(
        "-o", "--output", dest="outputs", action=_Output, default=[], metavar=metavar, help=what
    )
    for option, fmt in (old or {}).items():
        use = f"-o/--output FILE.{fmt}" if fmt else "-o/--output"
        parser.add_argument(
            option, dest="outputs", action=_Output, fmt=fmt, use=use, help=argparse.SUPPRESS
        )


def add_plot(parser: argparse.ArgumentParser, what: str = "a summary figure") -> None:
    parser.add_argument("--plot", metavar="FILE", help=f"write {what} (.png, .pdf or .svg)")


def add_animation(
    parser: argparse.ArgumentParser, what: str = "an animation", old: str | None = None
) -> None:
    parser.add_argument("--animate", metavar="FILE", help=f"write {what} (.gif)")
    if old:
        deprecated(parser, old, "animate", "--animate FILE.gif", metavar="FILE")


def spelling(args: argparse.Namespace, dest: str, default: str) -> str:
    """The option the user wrote for ``dest`` (an old spelling, if that was it)."""
    return str(getattr(args, "_spelling", {}).get(dest, default))


def check_writable(path: str, option: str = "-o/--output") -> None:
    """Refuse an output path (of ``option``) whose folder does not exist, before any work."""
    folder = Path(path).parent
    if not folder.is_dir():
        raise InputError(option, path, "a file in an existing folder")


def check_file(path: str | None, option: str, suffixes: Mapping[str, str]) -> None:
    """Refuse, before any work, a ``path`` of ``option`` in a missing folder or with a
    suffix not among ``suffixes``."""
    if path:
        check_writable(path, option)
        if Path(path).suffix.lower() not in suffixes:
            raise InputError(option, path, "a file ending in " + " or ".join(suffixes))


def outputs(args: argparse.Namespace, formats: Mapping[str, str]) -> list[tuple[str, str]]:
    """``(path, format)`` of each ``-o/--output`` (or old spelling), checked before any
    work: an existing folder, a suffix among ``formats`` unless an old spelling fixed the
    format (``--csv run.txt`` writes CSV, as it did)."""
    checked = []
    for path, fmt, option in getattr(args, "outputs", None) or []:
        check_writable(path, option)
        if fmt is None:
            fmt = formats.get(Path(path).suffix.lower())
            if fmt is None:
                raise InputError(option, path, "a file ending in " + " or ".join(formats))
        checked.append((path, fmt))
    return checked


def wrote(path: Any) -> None:
    """Say on standard error that ``path`` was written."""
    log.info("wrote %s", path)


def deg(angle: float, digits: int = 3, *, signed: bool = True) -> str:
    """An angle [rad] as printed: degrees, counter-clockwise positive (``+12.345 deg``)."""
    return f"{np.degrees(angle):{'+' if signed else ''}.{digits}f} deg"


#: The solvers' statuses (IPOPT's, fatrop's under IPOPT's names, :mod:`planner.kkt_newton`'s)
#: in words; the plan file keeps the status itself.
STATUS_WORDS = {
    "Solve_Succeeded": "converged",
    "Feasible_Not_Optimal": "stopped short of an optimum; the plan is the feasible motion "
    "shooting found (or a better one the solver reached), not proven optimal,",
    "Solved_To_Acceptable_Level": "converged to its looser, acceptable tolerance",
    "Newton_Converged": "converged (the last stage by Newton's method)",
    "Newton_Diverged": "diverged (Newton's method)",
    "Newton_Singular": "met a singular system (Newton's method)",
    "Maximum_Iterations_Exceeded": "ran out of iterations",
    "Maximum_CpuTime_Exceeded": "ran out of time",
    "Maximum_WallTime_Exceeded": "ran out of time",
    "Infeasible_Problem_Detected": "found no feasible motion (a point of least infeasibility)",
    "Search_Direction_Becomes_Too_Small": "stalled (its steps became too small)",
    "Restoration_Failed": "could not get back to a feasible point",
    "Diverging_Iterates": "diverged",
    "Error_In_Step_Computation": "could not compute a step",
    "Invalid_Number_Detected": "met a NaN or an infinity",
    "Feasible_Point_Found": "found a feasible point, not an optimum",
    "User_Requested_Stop": "was stopped early",
    "Not_Enough_Degrees_Of_Freedom": "had too few free variables",
    "Invalid_Option": "was given an invalid option",
    "Internal_Error": "failed internally",
}


def status_words(status: Any) -> str:
    """A solver's status in words (``"Solve_Succeeded"`` → ``"converged"``)."""
    text = str(status)
    return STATUS_WORDS.get(text, text.replace("_", " ").lower())


def solver_line(solver: Mapping[str, Any]) -> str:
    """``the solver converged in 5 iterations (0.013 s)`` from a plan's ``solver`` record."""
    log.debug("solver %s, status %s", solver.get("name"), solver.get("status"))
    return (
        f"the solver {status_words(solver.get('status'))} in {solver.get('iterations')} "
        f"iterations ({float(solver.get('solve_time_s', np.nan)):.3f} s)"
    )


def intervals_text(intervals: int) -> str:
    """``25 intervals (26 knots)``."""
    return f"{intervals} intervals ({intervals + 1} knots)"
