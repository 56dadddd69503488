"""The ``wbc-studio`` command line."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path

#: subcommand name -> (help, add_arguments, run); other modules register here.
COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None], Callable]] = {}


def command(name: str, help: str, add_arguments: Callable[[argparse.ArgumentParser], None]):
    """Register ``func(args) -> int`` as the subcommand ``name``."""

    def register(func):
        COMMANDS[name] = (help, add_arguments, func)
        return func

    return register


def _robots_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cache-dir", type=Path, default=None, help="mesh cache folder")


@command("robots", "list the robot catalog", _robots_args)
def _robots(args) -> int:
    import robots

    for name in robots.names():
        print(robots.load(name, cache_dir=args.cache_dir).summary())
    return 0


def _sim_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", help="robot name (see `wbc-studio robots`)")
    p.add_argument("--seconds", type=float, default=3.0, help="simulated time (s)")
    p.add_argument("--cache-dir", type=Path, default=None, help="mesh cache folder")


@command("sim", "hold the default posture under joint servos and summarize", _sim_args)
def _sim(args) -> int:
    from wbc.hold import hold_posture

    result = hold_posture(args.robot, args.seconds, cache_dir=args.cache_dir, progress=True)
    print(result.format())
    return 0


def _bench_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", help="benchmark name")
    p.add_argument("--json", action="store_true", help="print the machine-readable object")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    p.add_argument("--full", action="store_true", help="full budget where a benchmark has one")
    p.add_argument("--ray-address", default=None, help="run rollouts on this Ray cluster")
    p.add_argument(
        "--load", action="store_true", help="live: the loop's deadlines under the studio's load"
    )


def _unsupported(func: Callable, **options) -> list[str]:
    """The options given (not None or False) that ``func``'s signature does not accept."""
    import inspect

    params = inspect.signature(func).parameters
    return [k for k, v in options.items() if v not in (None, False) and k not in params]


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _call_with_supported(func: Callable, *args, **options):
    """Call ``func`` with the options given (not None or False).

    Raises:
        TypeError: an option given that ``func`` does not take (a flag must not be
            accepted and then ignored); the message names the flag.
    """
    bad = _unsupported(func, **options)
    if bad:
        raise TypeError(f"{', '.join(_flag(k) for k in bad)} has no effect here")
    return func(*args, **{k: v for k, v in options.items() if v not in (None, False)})


def format_cases(result: dict) -> str:
    """Return a bench result as an aligned text table, with ratios to wbc-studio."""
    rows = result["cases"]
    ours = {r["case"]: r["median_us"] for r in rows if r["impl"] == "wbc-studio"}
    lines = [f"{'case':<24} {'impl':<12} {'median µs':>12} {'p99 µs':>12} {'n':>7} {'ratio':>7}"]
    for r in rows:
        base = ours.get(r["case"])
        ratio = f"{r['median_us'] / base:7.2f}" if base else "      -"
        lines.append(
            f"{r['case']:<24} {r['impl']:<12} {r['median_us']:>12.1f} {r['p99_us']:>12.1f} "
            f"{r['n']:>7d} {ratio}"
        )
    lines.append("ratio = median / median of wbc-studio on the same case (> 1: wbc-studio faster)")
    return "\n".join(lines)


def _resolve(lookup, name: str):
    """``lookup(name)``, or None after printing why the name is unknown (its KeyError)."""
    try:
        return lookup(name)
    except KeyError as exc:
        print(exc.args[0], file=sys.stderr)
        return None


@command("bench", "run a benchmark against its peers", _bench_args)
def _bench(args) -> int:
    from experiments import bench

    run = _resolve(bench.get, args.name)
    if run is None:
        return 2
    bad = _unsupported(run, quick=args.quick, full=args.full, ray_address=args.ray_address)
    if bad:
        flags = ", ".join(_flag(k) for k in bad)
        print(f"benchmark {args.name!r} does not take {flags}", file=sys.stderr)
        return 2
    result = _call_with_supported(
        run,
        quick=args.quick,
        full=args.full or None,
        ray_address=args.ray_address,
        load=args.load or None,
    )
    print(json.dumps(result, indent=2) if args.json else format_cases(result))
    return 0


def _experiment_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", help="experiment name, a group (chapter4, chapter5, chapter6) or all")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--quick", action="store_true", help="reduced budget")
    p.add_argument("--ray-address", default=None, help="run rollouts on this Ray cluster")


def run_experiment(
    name: str, out: Path, quick: bool = False, ray_address: str | None = None
) -> dict:
    """Run one experiment, write ``out/report.json`` and return the report."""
    import time

    import experiments

    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    body = _call_with_supported(experiments.get(name), out, quick=quick, ray_address=ray_address)
    report = {"experiment": name, "metrics": body["metrics"], "checks": body["checks"]}
    report.update({k: v for k, v in body.items() if k not in report})
    report.setdefault("seconds", time.perf_counter() - start)
    (out / "report.json").write_text(json.dumps(report, indent=2))
    return report


@command("experiment", "run a thesis experiment and write DIR/report.json", _experiment_args)
def _experiment(args) -> int:
    import experiments

    names = _resolve(experiments.expand, args.name)
    if names is None:
        return 2
    for name in names:
        bad = _unsupported(experiments.get(name), quick=args.quick, ray_address=args.ray_address)
        if bad:
            flags = ", ".join(_flag(k) for k in bad)
            print(f"experiment {name!r} does not take {flags}", file=sys.stderr)
            return 2
    group = len(names) > 1 or args.name != names[0]
    failed, reports = [], {}
    for name in names:
        report = run_experiment(
            name, args.out / name if group else args.out, args.quick, args.ray_address
        )
        seconds = report["seconds"]
        reports[name] = report
        bad = [c for c, ok in report["checks"].items() if not ok]
        failed += [f"{name}:{c}" for c in bad]
        print(
            f"{name}: {len(report['checks']) - len(bad)}/{len(report['checks'])} checks "
            f"passed ({seconds:.0f} s)",
            flush=True,
        )
    if group:
        from experiments.chapter4.summary import write_summary

        print(f"summary: {write_summary(args.out, reports)}")
    if failed:
        print("failed checks: " + ", ".join(failed), file=sys.stderr)
        return 1
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser with every registered subcommand."""
    import server.commands  # noqa: F401  (registers the server's own subcommands)

    parser = argparse.ArgumentParser(prog="wbc-studio", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (help_, add_arguments, _) in COMMANDS.items():
        add_arguments(sub.add_parser(name, help=help_))
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``wbc-studio`` console script."""
    # Before numpy loads: the control loop's matrices are small, threads only contend.
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    args = build_parser().parse_args(argv)
    from learning.optional import MissingExtra

    try:
        return COMMANDS[args.command][2](args) or 0
    except MissingExtra as exc:  # an optional dependency: say which extra installs it
        print(f"wbc-studio {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    # Subcommands register into ``server.cli``; under ``python -m`` this module is
    # ``__main__``, a different module object, so run the registered one.
    from server.cli import main as _registered_main

    sys.exit(_registered_main())
