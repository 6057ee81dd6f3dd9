"""``fusionstereo plugins``: list installed plugins, or run the kit's contract checks on them."""
from __future__ import annotations

import json


def cmd_plugins(args) -> int:
    from ..plugin.registry import get_registry  # deferred: parsing stays fast
    reg = get_registry()
    infos = reg.all(args.kind)
    if args.check:
        return _check(infos, args.examples, reg)
    rows = [i.describe() for i in infos]
    if args.json:
        print(json.dumps(rows, indent=2, default=str))
        return 0
    kind = None
    for r in rows:
        if r["kind"] != kind:
            kind = r["kind"]
            print(f"\n{kind}:")
        inv = f"  [invariant to: {', '.join(r['invariances'])}]" if r.get("invariances") else ""
        print(f"  {r['name']:<16} {r['summary']}{inv}")
        for pname, p in r["parameters"].items():
            print(f"      {pname} ({p['type']}, default {p['default']!r}): {p['doc']}")
        print(f"      from {r['distribution']} {r['version']} ({r['module']})")
    return 0


def _check(infos, examples, reg) -> int:
    from ..testing import check_installed  # deferred: hypothesis is only needed here
    failed = 0
    for info in infos:
        outcome = check_installed(info, examples, reg)
        if outcome is None:
            continue
        if isinstance(outcome, str):
            print(f"SKIP  {info.kind} {info.name}: {outcome}")
            continue
        print(outcome)
        failed += len(outcome.failures())
    print(f"\n{failed} check(s) failed" if failed else "\nall checks passed")
    return 1 if failed else 0


def add_parser(sub) -> None:
    sp = sub.add_parser("plugins", help="list installed plugins")
    sp.add_argument("--json", action="store_true", help="a JSON array, one object per plugin")
    sp.add_argument("--kind", help="only this kind (cost, segmenter, ...)")
    sp.add_argument("--check", action="store_true",
                    help="run the contract checks of fusionstereo.testing on each plugin")
    sp.add_argument("--examples", type=int, default=25, help="generated examples per check")
    sp.set_defaults(func=cmd_plugins)
