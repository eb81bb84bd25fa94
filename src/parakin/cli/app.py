"""Command line: ``parakin simulate`` (the paper's Sprint Z3 example and user paths),
``parakin forward`` (forward position kinematics), ``parakin retime`` (time-optimal
retiming under actuator limits), ``parakin workspace``, ``parakin export-c``,
``parakin info``, ``parakin compile``.

This module is the parser, the error handling and the signals; each command is a module
of its own (``parakin.cli.simulate``, ...: ``add_parser`` and ``run``), what they share is
in ``parakin.cli._common``.

Exit status: 0 success; 2 bad options or input (one-line message, nothing
written); 130 / 143 interrupted by SIGINT (Ctrl-C) / SIGTERM (one line;
nothing written, the cache left consistent); 1 an unexpected internal error.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import re
import signal
import sys

from parakin import budget, progress
from parakin._version import __version__
from parakin.cli import (
    _common,
    control,
    export_c,
    export_mjcf,
    forward,
    info,
    retime,
    show,
    simulate,
    workspace,
)
from parakin.cli import compile as compile_command
from parakin.cli import design as design_command
from parakin.cli import identify as identify_command
from parakin.cli import stiffness as stiffness_command
from parakin.cli._common import Interrupted, UsageError
from parakin.errors import (
    CompilerUnavailableError,
    FileAccessError,
    GeneratedArtifactError,
    MemoryBudgetError,
)
from parakin.mechanisms import DescriptionError
from parakin.runtime import c_build, description_cache
from parakin.runtime import threads as batch_threads

# the commands in the order of `parakin --help`
COMMANDS = {"simulate": simulate, "forward": forward, "info": info, "workspace": workspace,
            "compile": compile_command, "retime": retime, "export-c": export_c, "export-mjcf": export_mjcf,
            "show": show, "control": control, "stiffness": stiffness_command, "identify": identify_command,
            "design": design_command}


class _ArgumentError(Exception):
    def __init__(self, parser: argparse.ArgumentParser, message: str):
        super().__init__(message)
        self.parser = parser
        self.message = message


class _Parser(argparse.ArgumentParser):
    """argparse that reports errors through :func:`main` (one line, a close
    match for a misspelled option or command) instead of printing usage."""

    def error(self, message):
        raise _ArgumentError(self, message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="parakin",
        description="Velocity and acceleration analysis of lower-mobility parallel manipulators "
                    "(screw theory, generalized Jacobian).")
    parser.add_argument("--version", action="version", version=f"parakin {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS.values():
        command.add_parser(sub)
    return parser


def _attach_negative_lists(argv: list[str]) -> list[str]:
    """``--q -0.1,0.2,0.3`` as ``--q=-0.1,0.2,0.3``: argparse takes a value that
    starts with '-' and is not a plain number for an option."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] in forward.LIST_OPTIONS + stiffness_command.LIST_OPTIONS and i + 1 < len(argv) and re.match(r"-[0-9.]", argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def _close_match(word: str, candidates) -> str:
    close = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def _argument_error(exc: _ArgumentError, parser: argparse.ArgumentParser, argv: list[str]) -> str:
    """argparse's message in one line, with a close match for a misspelled
    option, subcommand or choice, and where to read more."""
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    command = next((a for a in argv if a in subparsers.choices), None)
    where = exc.parser if exc.parser is not parser else subparsers.choices.get(command, parser)
    message = " ".join(exc.message.split())
    hint = ""
    if message.startswith("unrecognized arguments:"):
        options = [o for a in where._actions for o in a.option_strings]
        for word in message.split(":", 1)[1].split():
            if word.startswith("-"):
                hint = _close_match(word.split("=", 1)[0], options)
                if hint:
                    break
            elif where is parser and command is None:
                hint = _close_match(word, subparsers.choices)
    elif "invalid choice:" in message:
        bad = re.search(r"invalid choice: '([^']*)'", message)
        choices = re.findall(r"'([^']*)'", message.split("choose from", 1)[-1])
        if bad and choices:
            hint = _close_match(bad.group(1), choices)
    return f"{where.prog}: error: {message}{hint}; see '{where.prog} --help'"


@contextlib.contextmanager
def _notes(shown: bool):
    """The compilation and derivation notes on stderr (parakin.runtime.c_build, description_cache)
    off for --quiet, for one command."""
    before = c_build.ANNOUNCE, description_cache.ANNOUNCE
    c_build.ANNOUNCE, description_cache.ANNOUNCE = before[0] and shown, before[1] and shown
    try:
        yield
    finally:
        c_build.ANNOUNCE, description_cache.ANNOUNCE = before


def _check_environment() -> None:
    """The environment variables every command reads, checked before any work (one line for all
    commands, whichever evaluation would read them first)."""
    try:
        batch_threads.check_environment()
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _install_handlers(previous: dict) -> None:
    """:func:`parakin.cli._common.on_signal` for SIGINT and SIGTERM (``previous`` gets the
    handlers before, to restore), or nothing outside the main thread.  SIGTERM like Ctrl-C:
    unwind (temporary files are removed on the way), then one line; during the renames of a
    result set both wait until it is complete.  Signals are deferred from before the first
    handler is installed until :func:`_main` is inside its ``try`` (:func:`_common.begin_run`)."""
    _common._SIGNAL_STATE.pending = []
    try:
        for s in _common.SIGNALS:
            previous[s] = signal.signal(s, _common.on_signal)
    except ValueError:  # not the main thread
        _common._SIGNAL_STATE.pending = None


def _restore_handlers(previous: dict) -> None:
    """Put back the handlers of :func:`_install_handlers` (signals deferred by the caller), then
    stop deferring."""
    try:
        for s, handler in previous.items():
            signal.signal(s, handler)  # (runs a signal still to be handled first: recorded)
    finally:
        _common._SIGNAL_STATE.pending = None


def main(argv=None) -> int:
    """The ``parakin`` command; returns the exit status.

    A signal is never a traceback, wherever it arrives: inside the command :func:`_main`
    reports it; one that arrives after (the run's outcome is then complete) or while the
    handlers are put back gives the exit status of the signal and says so."""
    previous: dict = {}
    status, late = 2, None
    try:
        _install_handlers(previous)
        status = _main(argv)
    except Interrupted as exc:  # after _main's own handling: the run had ended
        late = exc.signum
    finally:
        _common._SIGNAL_STATE.pending = pending = []  # first (no call before it: no handler runs earlier)
        _restore_handlers(previous)
    late = next((s for s in (late, pending[0] if pending else None, _common._SIGNAL_STATE.received)
                 if s is not None), None)  # received: a signal whose exception was lost on the way
    if late is not None and status < 128:
        written = _common._SIGNAL_STATE.written
        what = f"interrupted after the results were written completely to {written}/" if written else "interrupted"
        print(f"parakin: {what}", file=sys.stderr)
        return 128 + late
    return status


def _main(argv) -> int:
    """:func:`main` within its signal handlers."""
    command = "parakin"
    try:
        _common.begin_run()
        parser = build_parser()
        argv = _attach_negative_lists(list(sys.argv[1:] if argv is None else argv))
        try:
            args = parser.parse_args(argv)
        except _ArgumentError as exc:
            print(_argument_error(exc, parser, argv), file=sys.stderr)
            return 2
        command = f"parakin {args.command}"
        try:
            _check_environment()
            # --max-memory (the commands that allocate by sizes the user types) for this command only
            with progress.closing(), _notes(not getattr(args, "quiet", False)), \
                    budget.limit(getattr(args, "max_memory", None)):
                return COMMANDS[args.command].run(args)
        except (UsageError, CompilerUnavailableError, GeneratedArtifactError, DescriptionError, FileAccessError,
                MemoryBudgetError, OSError) as exc:
            print(f"{command}: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return 2
    except (KeyboardInterrupt, Interrupted) as exc:
        _common._SIGNAL_STATE.pending = []  # a second signal while saying so: ignored (main restores)
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        written = exc.written if isinstance(exc, Interrupted) else None
        what = (f"interrupted after the results were written completely to {written}/" if written
                else "interrupted; nothing written")
        print(f"{command}: {what}", file=sys.stderr)
        return 128 + signum


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
