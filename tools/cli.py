"""What every command-line tool of ``tools/`` shares: bad input is one line on stderr and exit 2.

A tool's ``main`` runs its body through :func:`run` (or reports a caught exception with
:func:`fail`): a :class:`UsageError`, any :class:`plant.errors.EmulatorError` and an
``OSError`` become ``PROG: error: MESSAGE`` on one line of stderr and exit code
:data:`EXIT_ERROR`, never a traceback; Ctrl-C becomes ``PROG: interrupted`` and
:data:`EXIT_INTERRUPTED`. Tools whose usage errors are reported the same
way (one line, no usage text) parse with :class:`Parser`; the others keep
:class:`argparse.ArgumentParser`'s own usage message and exit code 2.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from plant.errors import EmulatorError

__all__ = ["ERRORS", "EXIT_ERROR", "EXIT_INTERRUPTED", "Parser", "UsageError", "check_output", "clock",
           "fail", "prog", "progress", "progress_line", "require_module", "run", "version"]

#: Exit code of bad usage or input.
EXIT_ERROR = 2

#: Exit code after Ctrl-C (SIGINT), as a shell reports a command it interrupted: 128 + 2.
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """The command line is malformed or inconsistent (reported like any bad input)."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors raise :class:`UsageError` instead of exiting.

    ``--help`` still prints and exits 0; a malformed command line reaches :func:`run` or
    :func:`fail` like any other bad input, so it is one line on stderr.
    """

    def error(self, message: str) -> NoReturn:
        """Raise :class:`UsageError` with argparse's ``message``."""
        raise UsageError(message)


#: What :func:`run` reports as bad input: usage, the project's own errors, file access.
ERRORS: tuple[type[Exception], ...] = (UsageError, EmulatorError, OSError)


def fail(prog: str, exc: BaseException) -> int:
    """Write ``PROG: error: MESSAGE`` on one line of stderr and return :data:`EXIT_ERROR`.

    Parameters
    ----------
    prog : str
        The tool's name as users type it (``fcu-tune``, ``python -m tools.nonlinear_gains``).
    exc : BaseException
        The error; a message spanning several lines is joined into one.
    """
    message = " ".join(str(exc).splitlines())
    sys.stderr.write(f"{prog}: error: {message}\n")
    return EXIT_ERROR


def run(prog: str, body: Callable[[], int], *,
        errors: tuple[type[BaseException], ...] = ERRORS) -> int:
    """Run a tool's ``body`` and return its exit code; ``errors`` become :func:`fail`'s one line.

    Ctrl-C (``KeyboardInterrupt``) ends the tool with ``PROG: interrupted`` on stderr and
    :data:`EXIT_INTERRUPTED`, no traceback; the ``with`` blocks it unwinds have closed what
    the body opened (files, a Dask cluster) by then.

    Parameters
    ----------
    prog : str
        The name in the error line.
    body : callable
        The tool's work; returns the exit code.
    errors : tuple of exception types
        What counts as bad input (default :data:`ERRORS`); anything else propagates.
    """
    try:
        return body()
    except errors as exc:
        return fail(prog, exc)
    except KeyboardInterrupt:
        sys.stderr.write(f"{prog}: interrupted\n")
        return EXIT_INTERRUPTED


def check_output(path: Path, option: str) -> None:
    """Raise :class:`UsageError` unless ``path`` can be written as a file, before any long work.

    The parent folder must exist and be writable, and ``path`` must not be a folder (nor
    an existing file that cannot be written). Nothing is created.

    Parameters
    ----------
    path : Path
        The output file.
    option : str
        The option that named it (``--json``), for the message.
    """
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise UsageError(f"{option} {path}: is a folder, not a file")
    if not parent.is_dir():
        raise UsageError(f"{option} {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise UsageError(f"{option} {path}: not writable")


def require_module(module: str, option: str, extra: str) -> None:
    """Raise :class:`UsageError` naming the extra to install unless ``module`` can be imported
    (an optional dependency, checked before any long work, without importing it).

    Parameters
    ----------
    module : str
        The module an option needs (``matplotlib``).
    option : str
        The option (``--plot``), for the message.
    extra : str
        The package extra that installs it (``plot``).
    """
    from importlib.util import find_spec

    if find_spec(module) is None:
        raise UsageError(f"{option} needs {module}, which is not installed: "
                         f"pip install 'fcu-emulator[{extra}]'")


def prog(name: str, *aliases: str) -> str:
    """The tool's name as started: the basename of ``sys.argv[0]`` when it is ``name`` or one
    of its ``aliases`` (a console script of ``pyproject.toml`` or a checkout shim in ``tools/``),
    else ``name`` (``python -m``, or ``main`` called in-process).

    Parameters
    ----------
    name : str
        The module's own name for the tool (``stepcmd``).
    aliases : str
        Its other console-script names (``fcu-step``).
    """
    used = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else ""
    return used if used in (name, *aliases) else name


def clock(seconds: float) -> str:
    """A duration as ``1m05s`` (or ``42s``), rounded to the second.

    >>> clock(65.2), clock(42.0)
    ('1m05s', '42s')
    """
    m, sec = divmod(round(seconds), 60)
    return f"{m}m{sec:02d}s" if m else f"{sec}s"


def progress(line: str) -> None:
    """Write one progress line on stderr, flushed at once (the results stay on stdout).

    The lines are whole (no carriage-return animation), so a CI log or a file that asks
    for them (``--progress``) keeps them readable.
    """
    sys.stderr.write(line + "\n")
    sys.stderr.flush()


def add_progress_options(parser: argparse.ArgumentParser, what: str) -> None:
    """``--quiet`` and ``--progress`` of a long run whose progress lines are ``what``.

    As usual for command-line tools, progress shows when stderr is a terminal;
    ``--progress`` shows it anyway (a CI log), ``--quiet`` never.
    """
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--quiet", action="store_true", help=f"no progress on stderr ({what})")
    group.add_argument("--progress", action="store_true",
                       help="progress on stderr even when it is not a terminal (a CI log, a file)")


def progress_reporter(args: argparse.Namespace) -> Callable[[str], None] | None:
    """:func:`progress` if the run's progress is to be shown (see :func:`add_progress_options`), else None."""
    if getattr(args, "quiet", False):
        return None
    if getattr(args, "progress", False) or sys.stderr.isatty():
        return progress
    return None


def progress_line(noun: str, k: int, n: int, what: str, outcome: str, elapsed_s: float) -> str:
    """The progress line of a long run after item ``k`` of ``n``: the count, what it was, its
    outcome, the wall time elapsed (s) and the ETA (the remaining items at the mean so far).

    >>> progress_line("step", 6, 24, "roll PID", "PASS", 60.0)
    'step 6 of 24 (roll PID): PASS; elapsed 1m00s, ETA 3m00s'
    """
    eta = elapsed_s / k * (n - k)
    return f"{noun} {k} of {n} ({what}): {outcome}; elapsed {clock(elapsed_s)}, ETA {clock(eta)}"


def version(package: str = "fcu-emulator") -> str:
    """The installed ``package``'s version, else the one ``pyproject.toml`` declares (a checkout)."""
    from importlib import metadata

    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        import tomllib

        pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
        try:
            return str(tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]["version"])
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            return "unknown"
