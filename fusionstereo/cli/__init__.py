"""The ``fusionstereo`` command line: argument parsing, and one thin function per command that
calls the documented Python API (one module per command group)."""
from __future__ import annotations

import argparse
import os
import sys

from .. import __version__
from ..plugin.errors import FusionStereoError, one_line
from . import analyze, fis, match, new_plugin, plugins, study

GLOBAL_FLAGS = {"--debug": "debug", "-q": "quiet", "--quiet": "quiet", "-v": "verbose",
                "--verbose": "verbose"}
# options whose value may start with a minus sign: a negative disparity range
SIGNED_VALUES = {"--disparities"}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fusionstereo", description="Fuzzy fusion of stereo matching costs, and designed "
        "experiments on how a matcher behaves under exposure and illumination changes.",
        epilog="--debug, -q/--quiet and -v/--verbose are accepted anywhere on the line. "
        "`fusionstereo COMMAND --help` shows a command's options and examples.")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress, only results and errors")
    p.add_argument("-v", "--verbose", action="store_true", help="more detail where a command has it")
    p.add_argument("--version", action="version", version=f"fusionstereo {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", help="one of:")
    for group in (plugins, match, new_plugin, fis, analyze, study):
        group.add_parser(sub)
    return p


def _split_globals(argv: list[str]) -> tuple[list[str], dict]:
    """The global flags taken out wherever they stand (before ``--``), and ``--disparities
    -20:-10`` joined so that the value is not read as an option."""
    rest, flags, i = [], {}, 0
    while i < len(argv):
        a = argv[i]
        if a == "--":
            rest += argv[i:]
            break
        if a in GLOBAL_FLAGS:
            flags[GLOBAL_FLAGS[a]] = True
        elif a in SIGNED_VALUES and i + 1 < len(argv) and argv[i + 1].startswith("-") \
                and argv[i + 1][1:2].isdigit():
            rest.append(f"{a}={argv[i + 1]}")
            i += 1
        else:
            rest.append(a)
        i += 1
    return rest, flags


def main(argv=None) -> int:
    from_shell = argv is None
    argv = list(sys.argv[1:] if argv is None else argv)
    argv, flags = _split_globals(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    for name in ("debug", "quiet", "verbose"):
        setattr(args, name, getattr(args, name, False) or flags.get(name, False))
    try:
        code = args.func(args)
        sys.stdout.flush()      # here, so that a closed pipe is caught below, not at exit
        if from_shell and getattr(args, "one_shot", False):
            _end_now(code)
        return code
    except BrokenPipeError:
        # the reader went away (`fusionstereo plugins | head -1`): end quietly, as cat does
        _silence_stdout()
        return 0
    except FusionStereoError as exc:
        if args.debug:
            raise
        print(f"fusionstereo: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fusionstereo: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # unexpected: still one line unless --debug
        if args.debug:
            raise
        print(f"fusionstereo: internal error: {type(exc).__name__}: {one_line(exc)} "
              "(run with --debug for the traceback)", file=sys.stderr)
        return 1


def _end_now(code: int) -> None:
    """End the process without tearing its modules down: a one-shot match has written and
    closed its files and holds nothing an exit handler must finish, and the teardown of
    numba's and the libraries' objects is about a quarter of the time from its last output
    to its end (0.03 of 0.11 s on Motorcycle). The streams are flushed first."""
    sys.stderr.flush()
    os._exit(code)


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush raises nothing."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
