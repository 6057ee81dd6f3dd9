"""The ``fusionstereo`` command line: argument parsing, and one thin function per command that
calls the documented Python API (one module per command group)."""
from __future__ import annotations

import argparse
import sys

from .. import __version__
from ..plugin.errors import FusionStereoError
from . import analyze, fis, match, new_plugin, plugins, study


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fusionstereo",
                                description="Fuzzy fusion of stereo matching costs.")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.add_argument("--version", action="version", version=f"fusionstereo {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for group in (plugins, match, new_plugin, fis, analyze, study):
        group.add_parser(sub)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except FusionStereoError as exc:
        if args.debug:
            raise
        print(f"fusionstereo: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fusionstereo: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # unexpected: still one line unless --debug
        if args.debug:
            raise
        print(f"fusionstereo: internal error: {type(exc).__name__}: {exc} "
              "(run with --debug for the traceback)", file=sys.stderr)
        return 1
