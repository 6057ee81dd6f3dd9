"""``fusionstereo plugins``: list installed plugins, or run the kit's contract checks on them."""
from __future__ import annotations

import tempfile

from ..plugin.errors import InputError
from ..plugin.params import did_you_mean
from .common import command, print_json


def cmd_plugins(args) -> int:
    from ..plugin.registry import get_registry  # deferred: parsing stays fast
    reg = get_registry()
    infos = reg.all(args.kind)
    failures = [f for f in reg.failures() if args.kind in (None, f.kind)]
    if args.name:
        chosen = [i for i in infos if i.name == args.name]
        if not chosen:
            known = sorted({i.name for i in infos})
            raise InputError(f"no plugin named {args.name!r}{did_you_mean(args.name, known)}; "
                           f"known: {', '.join(known)}")
        infos = chosen
    if args.check:
        return _check(infos, args.examples, reg, failures)
    rows = [{"status": "ok", **i.describe()} for i in infos]
    if args.json:
        print_json(rows + [f.describe() for f in failures], indent=2, default=str)
        return 0
    kind = None
    for r in rows:
        if r["kind"] != kind:
            print(f"{'' if kind is None else chr(10)}{r['kind']}:")
            kind = r["kind"]
        inv = f"  [invariant to: {', '.join(r['invariances'])}]" if r.get("invariances") else ""
        print(f"  {r['name']:<16} {r['summary']}{inv}")
        for pname, p in r["parameters"].items():
            print(f"      {pname} ({p['type']}, default {p['default']!r}): {p['doc']}")
        print(f"      from {r['distribution']} {r['version']} ({r['module']})")
    if failures:
        print("\nfailed to load:")
        for f in failures:
            print(f"  {f.entry_point} from {f.distribution} {f.version}: {f.cause}")
    return 0


def _check(infos, examples, reg, failures) -> int:
    # deferred: hypothesis is only needed here
    from hypothesis import configuration

    from ..testing import check_installed
    failed, checked, unchecked = 0, 0, set()
    # hypothesis keeps what it learns (the constants of the code it reads) in .hypothesis/
    # under the working directory: a check of installed plugins writes nothing there
    with tempfile.TemporaryDirectory(prefix="fusionstereo-check-") as home:
        configuration.set_hypothesis_home_dir(home)
        try:
            for info in infos:
                outcome = check_installed(info, examples, reg)
                if outcome is None:
                    unchecked.add(info.kind)
                    continue
                if isinstance(outcome, str):
                    print(f"SKIP  {info.kind} {info.name}: {outcome}")
                    continue
                print(outcome)
                checked += 1
                failed += len(outcome.failures())
        finally:
            configuration.set_hypothesis_home_dir(None)
    for f in failures:
        print(f"FAIL  plugin {f.entry_point} from {f.distribution} {f.version} failed to load: "
              f"{f.cause}")
    broken = f"{len(failures)} plugin(s) failed to load" if failures else ""
    checks = f"{failed} check(s) failed" if failed else ""
    # a kind without a contract check is said so, not counted as passed
    none = f"no contract check for kind {', '.join(sorted(unchecked))}" if unchecked else ""
    summary = "; ".join(x for x in (checks, broken) if x)
    passed = "all checks passed" if checked else ""
    print("\n" + "; ".join(x for x in (summary or passed, none) if x))
    return 1 if failed or failures else 0




EPILOG_PLUGINS = [
    'fusionstereo plugins                      every installed plugin, with its parameters',
    'fusionstereo plugins --kind cost --json   the costs, as JSON (failed plugins: status "error")',
    "fusionstereo plugins --check              the kit's contract checks on every plugin",
    'fusionstereo plugins --check zsad         ... on one plugin, by name',
]


def add_parser(sub) -> None:
    sp = command(sub, "plugins", "list installed plugins, or check them",
        "List the installed plugins of every kind (or one), with "
                        "their parameters and the distribution that provides them, or run the "
                        "contract checks of fusionstereo.testing on them. Plugins that failed "
                        "to load are listed with their error; --check then exits 1.",
        EPILOG_PLUGINS)
    sp.add_argument("name", nargs="?", help="only the plugin of this name")
    sp.add_argument("--json", action="store_true",
                    help="a JSON array, one object per plugin (status 'ok' or 'error')")
    sp.add_argument("--kind", help="only this kind (cost, segmenter, ...)")
    sp.add_argument("--check", action="store_true",
                    help="run the contract checks of fusionstereo.testing on each plugin; exit 1 "
                    "when a check fails or a plugin failed to load")
    sp.add_argument("--examples", type=int, default=25,
                    help="generated examples per property check (default 25)")
    sp.set_defaults(func=cmd_plugins)
