"""Command line: ``planner thesis|simulate|plan|verify|replay|export-mjcf|figure|bench ...``.

Results go to standard output; what the program is doing (progress, the files it wrote,
warnings) to standard error, at the level ``-q``/``-v`` choose (:mod:`planner.progress`).
Errors the package raises on purpose end the program with status 2 and one line on
standard error, never a traceback. The option vocabulary is :mod:`planner.cli_common`'s;
the commands live in :mod:`planner.cli_simulate`, :mod:`planner.cli_plan`,
:mod:`planner.cli_replay` and :mod:`planner.cli_grasp`.
"""

from __future__ import annotations

import argparse
import logging
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import __version__
from .cli_common import (
    FIGURE,
    DeprecatedOptionWarning,
    Parser,
    add_outputs,
    add_verbosity,
    check_writable,
    log,
    outputs,
    spelling,
    status_words,
    wrote,
)
from .cli_plan import parse_goal, parse_hemi_goal
from .exceptions import InputError, PlannerError, UnitWarning
from .progress import level_for, logging_to_stderr, quiet_library, step

__all__ = ["check_writable", "main", "parse_goal", "parse_hemi_goal"]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    from .cli_grasp import grasp_file_index

    parser = _parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    index = grasp_file_index(argv, ("card", "hemi-ellipsoid"))
    if index is not None:
        argv.insert(index, "grasp")  # planner simulate FILE: a grasp file, not a built-in problem
    args = parser.parse_args(argv)
    if not hasattr(args, "run"):
        parser.print_usage(sys.stderr)
        print("planner: error: a COMMAND is required (planner --help lists them)", file=sys.stderr)
        return 2
    args.level = level_for(args.verbose, args.quiet)
    try:
        with logging_to_stderr(args.level), warnings.catch_warnings():
            warnings.simplefilter("always", UnitWarning)
            warnings.simplefilter("always", DeprecatedOptionWarning)
            warnings.showwarning = _show_warning
            try:
                code = int(args.run(args))
            except PlannerError as exc:
                log.error("%s", _error_text(exc))
                return 2
            for message in getattr(args, "_deprecated", []):
                warnings.warn(message, DeprecatedOptionWarning, stacklevel=1)
            return code
    except BrokenPipeError:
        # The reader went away (e.g. `| head`): stop quietly, as Unix tools do.
        sys.stderr.close()
        return 0


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    """A warning as one line on standard error (``planner: warning: ...``)."""
    module = getattr(category, "__module__", "")
    tag = "" if module.startswith("planner") else f" [{category.__name__}]"
    logging.getLogger("planner").warning("%s%s", message, tag)


def _error_text(exc: PlannerError) -> str:
    """The error's message, a solver's raw status put in words (the plan file keeps it)."""
    text = str(exc)
    status = getattr(exc, "status", "")
    if status and isinstance(status, str) and f"solver status: {status}" in text:
        text = text.replace(f"solver status: {status}", f"the solver {status_words(status)}")
    return text


def _parser() -> argparse.ArgumentParser:
    from .cli_grasp import add_grasp_parser
    from .cli_plan import add_plan_parsers, add_verify_parser
    from .cli_replay import add_replay_parsers
    from .cli_simulate import add_simulate_parsers, add_thesis_parsers

    parser = Parser(
        prog="planner",
        description="Dexterous sliding manipulation with soft fingertips.",
        epilog="-o/--output FILE: a command's result, in the format its suffix names.\n"
        "-q/--quiet, -v/--verbose: on every command. COMMAND --help lists the rest.",
    )
    parser.add_argument("--version", action="version", version=f"planner {__version__}")
    add_verbosity(parser, top=True)
    commands = parser.add_subparsers(title="commands", metavar="COMMAND")
    add_thesis_parsers(commands)
    add_grasp_parser(add_simulate_parsers(commands))
    add_plan_parsers(commands)
    add_verify_parser(commands)
    add_replay_parsers(commands)

    figure = commands.add_parser("figure", help="regenerate a figure of the thesis by name")
    add_verbosity(figure)
    figure.add_argument("name", nargs="?", help="figure name (see --list)")
    add_outputs(figure, "write it: .png, .pdf or .svg; repeatable", old={"--out": None})
    figure.add_argument("--list", action="store_true", help="list the figures")
    figure.set_defaults(run=_run_figure)

    bench = commands.add_parser("bench", help="run the solver benchmarks, write CSV + Markdown")
    add_verbosity(bench)
    bench.add_argument(
        "which",
        choices=["qp", "nlp", "all"],
        help="the per-step RB/NRB QP, the plan NLP, or both",
    )
    bench.add_argument(
        "--settings",
        choices=["default", "quick"],
        default="default",
        help="preset (quick: under a minute each)",
    )
    bench.add_argument(
        "-o", "--output", dest="folder", metavar="DIR", default=".", help="folder for the results"
    )
    from .cli_common import deprecated

    deprecated(bench, "--out", "folder", "-o/--output DIR", metavar="DIR")
    bench.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="worker processes for the plan-NLP sweep (default: one per core; the QP "
        "benchmark times microseconds and runs in one process)",
    )
    bench.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the plan-NLP sweep on this Dask scheduler (needs planner[dask])",
    )
    bench.set_defaults(run=_run_bench)
    return parser


def _run_figure(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from .plotting import FIGURES, make_figure, save_figure

    if args.list or not args.name:
        for name, what in FIGURES.items():
            print(f"{name:>20}  {what}")
        return 0
    files = outputs(args, FIGURE)
    if not files:
        raise InputError("-o/--output", None, "a file to write the figure to (.png/.pdf/.svg)")
    figure = make_figure(args.name)
    for path, _ in files:
        wrote(save_figure(figure, path))
    return 0


def _run_bench(args: argparse.Namespace) -> int:
    from .bench.nlp import run_nlp_benchmark
    from .bench.qp import run_qp_benchmark

    out = Path(args.folder)
    if out.exists() and not out.is_dir():
        raise InputError(
            spelling(args, "folder", "-o/--output"),
            args.folder,
            "a folder (or a path where one can be created)",
        )
    runs: dict[str, Any] = {"qp": run_qp_benchmark, "nlp": run_nlp_benchmark}
    for name in ("qp", "nlp") if args.which == "all" else (args.which,):
        log.info("%s benchmark (%s):", name, args.settings)
        sweep = {"jobs": args.jobs, "scheduler": args.scheduler} if name == "nlp" else {}
        with quiet_library(args.level):  # its own bar says how far it is
            result = runs[name](
                args.settings, out, progress=lambda done, total: step("", done, total), **sweep
            )
        for set_name, why in getattr(result, "left_out", {}).items():
            log.info("%s benchmark left out %s: %s", name, set_name, why)
        for key, value in result.headline.items():
            print(
                f"{name} {key}: {value:.4g}"
                if isinstance(value, float)
                else f"{name} {key}: {value}"
            )
        print(f"wrote {result.csv_path} {result.markdown_path}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
