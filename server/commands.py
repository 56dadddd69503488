"""Subcommands that live with the server (``serve``); imported by :mod:`server.cli`."""

from __future__ import annotations

import argparse
from pathlib import Path

from server.cli import command


def _serve_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="bind address (non-loopback needs a token)")
    p.add_argument("--port", type=int, default=8000, help="HTTP port")
    p.add_argument("--data-dir", type=Path, default=None, help="session store folder")
    p.add_argument("--robot", default=None, help="robot of the live scene (default: the session's)")
    p.add_argument("--ray-address", default=None, help="Ray cluster for optimization rollouts")
    p.add_argument("--viser-port", type=int, default=8080, help="port of the 3D scene")
    p.add_argument("--token", default=None, help="access token (generated for non-loopback)")
    p.add_argument(
        "--allowed-host",
        action="append",
        default=[],
        help="a host name the studio answers to besides the bound address (repeatable)",
    )
    p.add_argument(
        "--loop",
        choices=("thread", "process"),
        default="process",
        help="run the live control loop in its own process (default) or on a server thread",
    )
    p.add_argument("--max-jobs", type=int, default=1, help="job processes at a time")
    p.add_argument("--no-rerun", action="store_true", help="do not start the rerun hub")


SHUTDOWN_GRACE_S = 3.0  # s


@command("serve", "start the studio (FastAPI, viser scene, live loop, rerun hub)", _serve_args)
def _serve(args) -> int:
    import uvicorn

    from server.app import create_app
    from server.config import StudioConfig, default_data_dir

    config = StudioConfig(
        host=args.host,
        port=args.port,
        data_dir=args.data_dir or default_data_dir(),
        robot=args.robot,
        ray_address=args.ray_address,
        token=args.token,
        allowed_hosts=tuple(args.allowed_host),
        viser_port=args.viser_port,
        loop=args.loop,
        max_jobs=args.max_jobs,
        rerun=not args.no_rerun,
    )
    if config.needs_token:
        print(f"access token (required on every request): {config.token}", flush=True)
        print(f"open http://{args.host}:{args.port}/?token={config.token}", flush=True)
    else:
        print(f"wbc-studio: open http://{args.host}:{args.port}/", flush=True)
    # Viewer streams (a running job's recording, the scene socket) may outlast us: on
    # shutdown they get a few seconds, then their tasks are cancelled.
    uvicorn.run(
        create_app(config),
        host=args.host,
        port=args.port,
        log_level="info",
        timeout_graceful_shutdown=SHUTDOWN_GRACE_S,
    )
    return 0


def _examples_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("sessions/examples"), help="output folder")
    p.add_argument(
        "--specs",
        type=Path,
        default=Path("wbc/specs"),
        help="folder of the example sessions' controller specs",
    )


@command(
    "make-examples", "regenerate the example sessions shipped with the package", _examples_args
)
def _make_examples(args) -> int:
    from learning.demonstrator.examples import ARM_EXAMPLES
    from server.examples import (
        G1_EXAMPLE,
        TALOS_EXAMPLE,
        arm_example_name,
        write_example,
        write_example_spec,
    )

    args.out.mkdir(parents=True, exist_ok=True)
    paths = [write_example(args.out / "rotate_object.wbcs")]
    paths.append(write_example(args.out / "rotate_panel_g1.wbcs", G1_EXAMPLE[0]))
    paths.append(
        write_example(args.out / "humanoids" / "rotate_panel_talos.wbcs", TALOS_EXAMPLE[0])
    )
    for family in ARM_EXAMPLES:
        paths.append(write_example(args.out / "arms" / arm_example_name(family), family))
    paths += [write_example_spec(path, args.specs) for path in list(paths)]
    for path in paths:
        print(f"wrote {path} ({path.stat().st_size} bytes)")
    return 0
