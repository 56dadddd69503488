"""Configuration of a studio server."""

from __future__ import annotations

import secrets
from dataclasses import dataclass, field
from pathlib import Path

import platformdirs

#: where the live loop may run (``serve --loop``)
LOOP_IMPLS = ("thread", "process")


def default_data_dir() -> Path:
    """The user data folder of wbc-studio."""
    return Path(platformdirs.user_data_dir("wbc-studio"))


#: the binds that need no token: only the local machine reaches them, and only these
#: exact names (another 127.0.0.0/8 address is not "the loopback the user asked for")
LOOPBACK_BINDS = frozenset({"127.0.0.1", "localhost", "::1"})


def is_loopback(host: str) -> bool:
    """Whether ``host`` is one of the loopback binds that need no token."""
    return host in LOOPBACK_BINDS


@dataclass
class StudioConfig:
    """What ``wbc-studio serve`` was started with.

    Attributes:
        host: bind address of the HTTP server; anything but loopback needs a token.
        port: HTTP port.
        data_dir: folder of the session store.
        robot: robot of the live scene; the active session's robot when None.
        ray_address: Ray cluster for optimization rollouts (local processes when None).
        token: access token; generated for non-loopback binds when None.
        allowed_hosts: host names the HTTP server answers to besides the bound address
            and the loopback names (``Host`` header check against DNS rebinding).
        viser: start the viser scene server.
        viser_port: viser's port (0: a free port).
        rerun: start the rerun hub.
        loop_hz: rate of the live control loop (Hz).
        max_jobs: job processes at a time.
        max_upload_bytes: limit of any request body (bytes).
        seed_examples: import the shipped example sessions into an empty store.
        loop: where the live loop runs: ``process`` (its own process, state shared
            through shared memory; no web traffic or job can stall it) or ``thread`` (a
            thread of the server process).
    """

    host: str = "127.0.0.1"
    port: int = 8000
    data_dir: Path = field(default_factory=default_data_dir)
    robot: str | None = None
    ray_address: str | None = None
    token: str | None = None
    allowed_hosts: tuple[str, ...] = ()
    viser: bool = True
    viser_port: int = 8080
    rerun: bool = True
    loop_hz: float = 250.0
    max_jobs: int = 1
    max_upload_bytes: int = 256 * 2**20
    seed_examples: bool = True
    loop: str = "process"

    def __post_init__(self) -> None:
        self.data_dir = Path(self.data_dir)
        if self.loop not in LOOP_IMPLS:
            raise ValueError(f"loop must be one of {', '.join(LOOP_IMPLS)}, got {self.loop!r}")
        if not is_loopback(self.host) and not self.token:
            self.token = secrets.token_urlsafe(24)

    @property
    def needs_token(self) -> bool:
        """Whether requests must carry the token."""
        return bool(self.token)
