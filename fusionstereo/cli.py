"""The ``fusionstereo`` command line."""
from __future__ import annotations

import argparse
import json
import sys
import time
import tomllib
from pathlib import Path

from .errors import FusionStereoError, InputError, ParameterError


def _parse_value(text: str):
    """A command-line value as TOML would read it (numbers, booleans, lists), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _key_values(items, what) -> dict:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ParameterError(f"{what} {item!r}: expected KEY=VALUE")
        k, v = item.split("=", 1)
        out[k.strip()] = _parse_value(v.strip())
    return out


def _range(text: str) -> tuple[int, int]:
    try:
        lo, hi = text.split(":")
        return int(lo), int(hi)
    except ValueError:
        raise InputError(f"--disparities {text!r}: expected MIN:MAX, two integers") from None


# -- plugins -------------------------------------------------------------------------------
def cmd_plugins(args) -> int:
    from .registry import get_registry
    reg = get_registry()
    infos = reg.all(args.kind)
    if args.check:
        return _check_plugins(reg, infos, args.examples)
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


def _check_plugins(reg, infos, examples) -> int:
    """Run the testing kit's contract checks on every plugin; a pass/fail table."""
    from .testing import check_plugin
    failed = 0
    for info in infos:
        if info.kind not in ("cost", "segmenter", "rulebase", "design"):
            continue
        try:
            params = {"array": "L9"} if info.kind == "design" and info.name == "taguchi" else {}
            if info.kind == "segmenter" and "n_segments" in info.parameters:
                params["n_segments"] = 40    # the kit's images are small
            plugin = reg.create(info.kind, info.name, params)
        except FusionStereoError as exc:   # e.g. a plugin with required parameters
            print(f"SKIP  {info.kind} {info.name}: needs parameters ({exc})")
            continue
        report = check_plugin(info.kind, plugin, examples)
        print(report)
        failed += len(report.failures())
    print(f"\n{failed} check(s) failed" if failed else "\nall checks passed")
    return 1 if failed else 0


# -- match ---------------------------------------------------------------------------------
def _dataset(args, reg):
    """The dataset of --dataset NAME (a folder means middlebury) with --dataset-param."""
    params = _key_values(args.dataset_param, "--dataset-param")
    name = args.dataset
    if Path(name).is_dir():
        params.setdefault("path", name)
        name = "middlebury"
    return reg.create("dataset", name, params, f"dataset {name!r}")


def _load_pair(args):
    from .registry import get_registry
    from .types import StereoPair
    reg = get_registry()
    if args.dataset:
        ds = _dataset(args, reg)
        pair = ds.load(args.pair)
        if args.disparities:
            pair.disparities = _range(args.disparities)
        if args.condition:
            from .condition import apply_named
            pair = apply_named(pair, args.condition, reg, seed=args.seed, dataset=ds, pair_id=args.pair)
        return pair
    if not (args.left and args.right):
        raise InputError("match: give LEFT and RIGHT image paths, or --dataset NAME")
    if not args.disparities:
        raise InputError("match: --disparities MIN:MAX is required with image paths")
    from .io import read_disparity, read_image
    left, right = read_image(args.left), read_image(args.right)
    gt = read_disparity(args.gt, args.gt_scale) if args.gt else None
    if gt is not None and gt.shape != left.shape[:2]:
        raise InputError(f"{args.gt}: ground truth is {gt.shape[1]} x {gt.shape[0]}, the "
                         f"images {left.shape[1]} x {left.shape[0]}")
    pair = StereoPair(left, right, _range(args.disparities), gt=gt, name=Path(args.left).stem)
    if args.condition:
        from .condition import apply_named
        pair = apply_named(pair, args.condition, reg, seed=args.seed)
    return pair


def _matcher(args):
    from .pipeline import matcher_from_file
    from .registry import get_registry
    reg = get_registry()
    name, params = args.matcher, {}
    if args.config:
        name, params = matcher_from_file(args.config, reg, name)
    name = name or "fusion"
    if args.set and name == "fusion" and not args.config:
        from .pipeline import KEYS
        params = {k: None for k in KEYS}
        params.update(reg.get("matcher", "fusion").default_pipeline())
    for item in args.set or []:
        key, value = _key_values([item], "--set").popitem()
        node = params
        parts = key.split(".")
        for part in parts[:-1]:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        node[parts[-1]] = value
    return reg.create("matcher", name, params, f"matcher {name!r}")


def cmd_match(args) -> int:
    from .io import write_colour, write_pfm, write_png16
    from .metrics import evaluate_pair
    matcher = _matcher(args)
    pair = _load_pair(args)
    pair.validate()
    for out in (args.out, args.png):
        if out and Path(out).is_dir():
            raise InputError(f"{out}: is a folder; a file path is expected")
    t = time.perf_counter()
    result = matcher.match(pair)
    seconds = time.perf_counter() - t
    report = {"pair": pair.name, "matcher": matcher.name,
              "disparities": list(pair.disparities), "seconds": seconds,
              "density": 100.0 * result.density,
              "timings": {k: round(v, 4) for k, v in result.timings.items()}}
    if result.extras.get("n_segments") is not None:
        report["segments"] = result.extras["n_segments"]
    if pair.gt is not None:
        report.update(evaluate_pair(result.values, pair))
    if args.out:
        if args.out.lower().endswith(".png"):
            write_png16(args.out, result.values)
        else:
            write_pfm(args.out, result.values)
        report["out"] = args.out
    if args.png:
        d0, d1 = pair.disparities
        write_colour(args.png, result.values, d0, d1, title=f"{pair.name}: {matcher.name}")
        report["png"] = args.png
    if args.json:
        print(json.dumps(report, indent=2, default=float))
    else:
        segs = f"  {report['segments']} segments" if "segments" in report else ""
        print(f"{pair.name}  {matcher.name}  disparities {pair.disparities[0]}:"
              f"{pair.disparities[1]}  {seconds:.2f} s  density {report['density']:.1f}%{segs}")
        if pair.gt is not None:
            print("  all known:  " + "  ".join(
                f"{k} {report[k]:.2f}" for k in ("bad0.5", "bad1", "bad2", "bad4", "avgerr", "rms")))
            print("  non-occl.:  " + "  ".join(
                f"{k} {report['nonocc_' + k]:.2f}" for k in ("bad0.5", "bad1", "bad2", "bad4",
                                                           "avgerr", "rms")))
        for key in ("out", "png"):
            if key in report:
                print(f"  wrote {report[key]}")
    return 0


def cmd_conditions(args) -> int:
    from .condition import SETS
    from .registry import get_registry
    reg = get_registry()
    level = reg.get("condition", "level")
    levels = {}
    for e in (0, 1, 2):
        for i in (0, 1, 2):
            steps = level(exposure=e, illumination=i)._compose.steps if (e, i) != (1, 1) else []
            levels[f"{e}{i}"] = steps
    info = {"sets": SETS, "levels": levels,
            "naming": "LE LI-RE RI: left view's exposure and illumination levels, then the "
                      "right view's; 1 1 is the identity",
            "plugins": [i.describe() for i in reg.all("condition")]}
    if args.json:
        print(json.dumps(info, indent=2, default=str))
        return 0
    for name, names in SETS.items():
        print(f"{name}: {', '.join(names)}")
    print("\nlevels (E I): the condition steps applied to a view")
    for k, steps in levels.items():
        text = "; ".join(f"{s['plugin']}(" + ", ".join(f"{a}={b}" for a, b in s.items() if a != "plugin") + ")"
                         for s in steps) or "identity"
        print(f"  {k}  {text}")
    print("\nmodels: " + ", ".join(i.name for i in reg.all("condition")))
    return 0


def cmd_compare(args) -> int:
    from .compare import default_methods, run_compare
    from .registry import get_registry
    reg = get_registry()
    ds = _dataset(args, reg)
    pairs = [p.strip() for p in args.pairs.split(",")] if args.pairs else ds.pairs()
    methods = [m.strip() for m in args.methods.split(",")] if args.methods else default_methods(reg)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    df, md, figures = run_compare(ds, pairs, args.conditions, methods, out, reg, seed=args.seed,
                                  figure_method=args.figure_method, quiet=args.quiet)
    print(md)
    print(f"wrote {out / 'comparison.csv'}, {out / 'comparison.md'}")
    for p in figures.values():
        print(f"figure {p}")
    return 0


def cmd_new_plugin(args) -> int:
    from .scaffold import new_plugin
    root = new_plugin(args.kind, args.name, args.dir)
    print(f"wrote {root}: pip install -e {root} && pytest {root}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fusionstereo",
                                description="Fuzzy fusion of stereo matching costs.")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    from . import __version__
    p.add_argument("--version", action="version", version=f"fusionstereo {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    sp = sub.add_parser("plugins", help="list installed plugins")
    sp.add_argument("--json", action="store_true", help="a JSON array, one object per plugin")
    sp.add_argument("--kind", help="only this kind (cost, segmenter, ...)")
    sp.add_argument("--check", action="store_true",
                    help="run the contract checks of fusionstereo.testing on each plugin")
    sp.add_argument("--examples", type=int, default=25, help="generated examples per check")
    sp.set_defaults(func=cmd_plugins)

    sm = sub.add_parser("match", help="match one stereo pair and score it")
    sm.add_argument("left", nargs="?", help="left (reference) image")
    sm.add_argument("right", nargs="?", help="right image")
    sm.add_argument("--disparities", help="search range MIN:MAX (pixels, inclusive)")
    sm.add_argument("--gt", help="ground truth of the left view (PFM or PNG)")
    sm.add_argument("--gt-scale", type=float, help="PNG ground truth value per pixel")
    sm.add_argument("--matcher", help="matcher plugin (default: fusion)")
    sm.add_argument("--config", help="TOML with a [pipeline] or a [matcher] table")
    sm.add_argument("--set", action="append", metavar="PATH=VALUE",
                    help="override a matcher or pipeline parameter by dotted path, the value "
                    "in TOML syntax (repeatable), e.g. --set 'costs={sad={}}' or "
                    "--set fuser.weight=0.3")
    sm.add_argument("--dataset", help="dataset plugin name, or a Middlebury folder")
    sm.add_argument("--dataset-param", action="append", metavar="KEY=VALUE",
                    help="dataset parameter (repeatable), e.g. path=DIR")
    sm.add_argument("--pair", help="pair id within the dataset (default: the first)")
    sm.add_argument("--condition", help="radiometric condition, e.g. 11-20 (left E I - right E I); "
                    "real images where the dataset has them, else the models")
    sm.add_argument("--seed", type=int, default=0, help="seed of the condition models' noise")
    sm.add_argument("--out", help="write the disparity map (.pfm, or .png as 16-bit)")
    sm.add_argument("--png", help="write a colourised PNG with a colour bar")
    sm.add_argument("--json", action="store_true", help="print one JSON object")
    sm.set_defaults(func=cmd_match)

    sp = sub.add_parser("compare", help="every method on every pair and condition: table and figures")
    sp.add_argument("--dataset", required=True, help="dataset plugin name, or a Middlebury folder")
    sp.add_argument("--dataset-param", action="append", metavar="KEY=VALUE")
    sp.add_argument("--pairs", help="pair ids, comma-separated (default: all)")
    sp.add_argument("--conditions", default="paper-six", help="condition set or name (default paper-six)")
    sp.add_argument("--methods", help="comma-separated: matcher names, fusion:PRESET or pipeline .toml "
                    "files (default: BM, SGBM, each single cost, the paper's mix and fuzzy sets, fusion)")
    sp.add_argument("--figure-method", help="method whose disparity maps the views figure shows "
                    "(default: the last)")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--out", required=True, help="folder for comparison.csv/.md and the figures")
    sp.add_argument("--quiet", action="store_true")
    sp.set_defaults(func=cmd_compare)

    sn = sub.add_parser("new-plugin", help="write a plugin package (code, entry point, tests, README)")
    sn.add_argument("kind", help="cost, segmenter or condition")
    sn.add_argument("name", help="plugin name, e.g. my-cost")
    sn.add_argument("--dir", default=".", help="folder to write the package into")
    sn.set_defaults(func=cmd_new_plugin)

    sc = sub.add_parser("conditions", help="list the condition sets and levels")
    sc.add_argument("--json", action="store_true")
    sc.set_defaults(func=cmd_conditions)

    from .cli_fis import add_parser as add_fis
    add_fis(sub)
    from .cli_analyze import add_parser as add_analyze
    add_analyze(sub)
    from .cli_study import add_parser as add_study
    add_study(sub)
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


if __name__ == "__main__":
    sys.exit(main())
