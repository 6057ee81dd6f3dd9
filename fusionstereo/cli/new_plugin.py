"""``fusionstereo new-plugin KIND NAME``: a plugin package that installs and tests itself."""
from __future__ import annotations

from ..plugin.scaffold import new_plugin


def cmd_new_plugin(args) -> int:
    root = new_plugin(args.kind, args.name, args.dir)
    print(f"wrote {root}: pip install -e {root} && pytest {root}")
    return 0


def add_parser(sub) -> None:
    sn = sub.add_parser("new-plugin", help="write a plugin package (code, entry point, tests, README)")
    sn.add_argument("kind", help="cost, segmenter or condition")
    sn.add_argument("name", help="plugin name, e.g. my-cost")
    sn.add_argument("--dir", default=".", help="folder to write the package into")
    sn.set_defaults(func=cmd_new_plugin)
