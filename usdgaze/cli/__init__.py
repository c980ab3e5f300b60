"""``usdgaze <command>``: one module per subcommand, each a thin shell over the library.

Exit codes: 0 success; 1 an unexpected error (a bug); 2 bad usage or bad input; 3 a check
found problems; 4 an input could not be read or an output could not be written.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Sequence

from usdgaze import __version__
from usdgaze.errors import UsageError, UsdgazeError

COMMANDS = ("generate", "validate", "render", "audit", "batch", "farm", "task", "models",
            "analyze", "fit", "inspect", "evaluate")


class ArgumentParser(argparse.ArgumentParser):
    """argparse that reports a usage mistake as one line (raised, so tests can catch it)."""

    def error(self, message: str):  # noqa: D401 - argparse's name
        raise UsageError(f"{message} (see '{self.prog} --help')")


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(
        prog="usdgaze",
        description="Emotion-driven eye movement written as reproducible USD gaze layers.",
        epilog="exit codes: 0 ok, 2 bad usage or input, 3 check failed, 4 unreadable input "
        "or unwritable output, 1 unexpected error (a bug)",
    )
    parser.add_argument("--version", action="version", version=f"usdgaze {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=ArgumentParser)
    sub.required = True
    from usdgaze.cli import (
        analyze,
        audit,
        batch,
        evaluate,
        farm,
        fit,
        generate,
        inspect,
        models,
        render,
        validate,
    )

    for module in (generate, validate, render, audit, batch, farm, models, analyze, fit, inspect,
                   evaluate):
        module.register(sub)
    return parser


class Terminated(BaseException):
    """SIGTERM (a farm cancelling the task): unwinds like Ctrl-C so no partial file stays."""


def _on_sigterm(signum, frame):
    raise Terminated()


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (never raises for a user mistake)."""
    args_in = list(sys.argv[1:] if argv is None else argv)
    import signal
    import threading

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _run(args_in)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _json_wanted(args_in: list[str], args) -> tuple[str | None, dict] | None:
    """(command, what it was run on) when the run asked for a ``--json`` report."""
    from usdgaze.cli import json_report

    command = getattr(args, "command", None)
    if args is None:  # the arguments did not parse: look for the flag itself
        command = next((a for a in args_in if a in COMMANDS), None)
        wanted = "--json" in args_in
    else:
        wanted = getattr(args, "json", None) is True
    if not wanted or command not in json_report.COMMANDS:
        return None
    subject = {key: str(getattr(args, key)) for key in ("path", "layer", "manifest")
               if getattr(args, key, None) is not None}
    return command, subject


def _fail_json(args_in: list[str], args, message: str, code: int) -> None:
    wanted = _json_wanted(args_in, args)
    if wanted is not None:
        from usdgaze.cli import json_report

        json_report.failure(wanted[0], wanted[1], message, code)


def cli_flag(field: str) -> str:
    """The command-line flag of a request field: ``min_blinks`` -> ``--min-blinks``."""
    return "--" + field.replace("_", "-")


def _run(args_in: list[str]) -> int:
    from usdgaze.cli import json_report

    json_report.reset()
    args = None
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(args_in)
        except SystemExit as exc:  # --help and --version end here
            return int(exc.code or 0)
        return int(args.run(args) or 0)
    except UsdgazeError as exc:
        message = exc.spelled(cli_flag)  # the core names fields; here they are flags
        _fail_json(args_in, args, message, exc.exit_code)
        print(f"usdgaze: error: {message}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        _remove_live_temporaries()
        _fail_json(args_in, args, "interrupted", 130)
        print("usdgaze: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        _remove_live_temporaries()
        _fail_json(args_in, args, "terminated", 143)
        print("usdgaze: terminated", file=sys.stderr)
        return 143
    except BrokenPipeError:
        return 0
    except OSError as exc:
        if exc.filename is None and exc.errno is not None:  # standard output went away
            print(f"usdgaze: error: cannot write to standard output ({exc.strerror})",
                  file=sys.stderr)
            return 4
        if exc.filename is not None:  # a path the file system refused (too long, a loop)
            from usdgaze.io.paths import shown

            print(f"usdgaze: error: {shown(os.fsdecode(exc.filename))}: "
                  f"{exc.strerror or 'cannot use this path'}", file=sys.stderr)
            return 4
        raise


def _remove_live_temporaries() -> None:
    """A signal may land where a ``with`` block's cleanup would have run: finish it here."""
    atomic = sys.modules.get("usdgaze.io.atomic")
    if atomic is not None:
        atomic.remove_live_temporaries()


def console_main() -> None:
    """Entry point of the ``usdgaze`` script: run, flush, and leave at once.

    Every output is written and closed before ``main`` returns; skipping the interpreter's
    teardown of the USD libraries saves a one-shot farm task tens of milliseconds.
    """
    code = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        mp_util = sys.modules.get("multiprocessing.util")
        if mp_util is not None:  # what teardown would do: release a stopped pool's semaphores,
            mp_util._run_finalizers(0)  # else the resource tracker warns after "interrupted"
    finally:
        os._exit(code)
