"""The ``srcdob`` command line: parses arguments and hands over to one command module.

Each sub-command lives in ``srcdob.commands.<name>`` with ``add_arguments(parser)`` and
``run(args) -> int``; modules are imported only when their command runs, so ``srcdob verify``
never pays for casadi or matplotlib.  Exit codes: 0 success, 1 a check failed or a
specification is infeasible, 2 bad input or a path the system refuses (one line on stderr, no
traceback), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM); nothing half-written.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
from collections.abc import Iterator, Sequence
from types import ModuleType
from typing import NoReturn

from srcdob import interrupt
from srcdob._version import __version__
from srcdob.errors import CheckFailed, InputError

__all__ = ["COMMANDS", "FLAGS", "main"]

# name -> one-line help; the module is srcdob.commands.<name>
COMMANDS: dict[str, str] = {
    "run": "the main job: verify, derive, analyse, simulate, tune and certify the study",
    "derive": "derive the model symbolically and write LaTeX, Markdown and JSON artifacts",
    "verify": "check every identity exactly and list the paper's errata (exit 1 on failure)",
    "analyse": "frequency analysis: Bode plots, sensitivities, margins, plant summary",
    "simulate": "time simulation of the digital controllers (disturbance steps, tracking)",
    "tune": "tune omega_C and omega_Q over the uncertainty range and write gain tables",
    "certify": "robust-stability certificates (LMIs) of designs over their J_L ranges",
    "report": "the design report (HTML and PDF) of a study, or rebuilt from a finished run",
    "fit": "identify J_M, B_M, J_L, B_L, K from a measured frequency response or time log",
    "sweep": "tune over a grid of study settings (design sweeps) on local processes or Dask",
    "synth": "synthetic identification data (frequency response or chirp log) from a study",
    "codegen": "C99 controller code for the drive from a gains.json, with its proof harness",
}


# the library's parameter names -> the flags that give them (a command module may add its own
# as FLAGS): library errors name the parameter, the command line the flag
FLAGS: dict[str, str] = {
    "workers": "--workers",
    "scheduler": "--scheduler",
    "grid": "--grid",
    "out": "--out",
    "formats": "--formats",
    "run_dir": "--from",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _build_parser(
    name: str | None,
) -> tuple[argparse.ArgumentParser, dict[str, ModuleType], dict[str, argparse.ArgumentParser]]:
    """The parser, the chosen command's module, and each command's own parser."""
    parser = _Parser(
        prog="srcdob",
        description="Robust resonance suppression for two-inertia servo joints: Self Resonance "
        "Cancellation control with the SRC disturbance observer (SRC + SRCDOB) against PID + DOB. "
        "Start with `srcdob run` (the main job on the built-in knee study).",
    )
    parser.add_argument("--version", action="version", version=f"srcdob {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    modules: dict[str, ModuleType] = {}
    parsers: dict[str, argparse.ArgumentParser] = {}
    for command, help_text in COMMANDS.items():
        command_parser = sub.add_parser(command, help=help_text, description=help_text)
        parsers[command] = command_parser
        if command == name:  # only the chosen command's module is imported
            module = importlib.import_module(f"srcdob.commands.{command}")
            module.add_arguments(command_parser)
            modules[command] = module
    return parser, modules, parsers


@contextlib.contextmanager
def _numerics(command: str) -> Iterator[None]:
    """For the commands that compute numerically: BLAS limited to one thread for the whole
    command (small matrices; the library's own entry points limit it too, but not the code
    between them). The BLAS libraries are loaded first so that the limit reaches them; this
    process is the command's own, so the limit leaks into nobody's program."""
    if command in ("verify", "derive"):
        yield
        return
    import numpy  # noqa: F401  (loads numpy's BLAS)
    import scipy.linalg  # noqa: F401  (and scipy's)

    from srcdob._threads import one_blas_thread

    with one_blas_thread():
        yield


def _check_environment() -> None:
    """The environment variables srcdob reads, checked before numpy or scipy is loaded (numpy
    reads ``SOURCE_DATE_EPOCH`` too, with a traceback where it is not an integer)."""
    import os

    from srcdob.validate import epoch_seconds

    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is not None:
        epoch_seconds("SOURCE_DATE_EPOCH", epoch)


def _chosen(argv: Sequence[str]) -> str | None:
    return next((a for a in argv if a in COMMANDS), None)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    parser, modules, parsers = _build_parser(_chosen(args_list))
    try:
        args, extra = parser.parse_known_args(args_list)
        if extra:  # named by the command's own parser: `srcdob tune: error: …`
            parsers[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as stop:
        return int(stop.code or 0)
    module = modules[args.command]
    try:
        _check_environment()
        with interrupt.handled(), _numerics(args.command):
            return int(module.run(args))
    except InputError as err:
        flags = {**FLAGS, **getattr(module, "FLAGS", {})}
        print(f"srcdob {args.command}: error: {err.renamed(flags)}", file=sys.stderr)
        return 2
    except CheckFailed as err:
        print(f"srcdob {args.command}: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as err:
        # staged outputs are moved into place only at the end: nothing half-written is left
        code = err.exit_code if isinstance(err, interrupt.Interrupted) else 130
        what = "terminated" if code == 143 else "interrupted"
        print(
            f"srcdob {args.command}: {what}; previous results left as they were",
            file=sys.stderr,
        )
        return code
    except OSError as err:  # an input or output path the system refuses
        where = f"{err.filename}: " if err.filename is not None else ""
        print(f"srcdob {args.command}: error: {where}{err.strerror or err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
