"""``fusionstereo new-plugin KIND NAME``: a plugin package that installs and tests itself."""
from __future__ import annotations


from ..plugin.scaffold import new_plugin
from .common import check_output, command, print_json


def cmd_new_plugin(args) -> int:
    check_output(args.dir, "--dir", folder=True)
    root = new_plugin(args.kind, args.name, args.dir)
    if args.json:
        print_json({"package": str(root), "kind": args.kind, "name": args.name,
                          "files": sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()),
                          "next": f"pip install -e {root} && pytest {root}"}, indent=2)
        return 0
    print(f"wrote {root}: pip install -e {root} && pytest {root}")
    return 0


EPILOG_NEW_PLUGIN = [
    'fusionstereo new-plugin cost my-cost --dir .',
    'pip install -e fusionstereo-my-cost && pytest fusionstereo-my-cost',
    'fusionstereo new-plugin segmenter my-seg --dir plugins --json',
]


def add_parser(sub) -> None:
    sn = command(sub, "new-plugin", "write a plugin package (code, entry point, tests, README)",
        "Write a package fusionstereo-NAME: the plugin's module with its hookimpl, a "
        "pyproject.toml whose entry point registers it, tests that run the kit's contract "
        "checks, and a README. Its tests pass as generated.",
        EPILOG_NEW_PLUGIN)
    sn.add_argument("kind", help="cost, segmenter, condition or equaliser")
    sn.add_argument("name", help="plugin name, e.g. my-cost")
    sn.add_argument("--dir", default=".", help="folder to write the package into (default: here)")
    sn.add_argument("--json", action="store_true", help="print what was written as JSON")
    sn.set_defaults(func=cmd_new_plugin)
