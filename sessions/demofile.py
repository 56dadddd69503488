"""One demonstration as arrays, and its Parquet file.

Columns of a demonstration file (one row per sample, all ``float64``):

========================  ======================================================
``t``                     time since the start of the recording (s), increasing
``q.<i>``                 configuration, pinocchio order, ``i = 0 … nq-1`` (rad, m)
``qd.<i>``                joint velocity, ``i = 0 … nv-1`` (rad/s, m/s)
``<a>~<b>.p<x|y|z>``      position of frame ``b`` relative to ``a``, in ``a`` (m)
``<a>~<b>.r<x|y|z>``      so(3) log vector of the rotation of ``b`` in ``a`` (rad)
``<a>~<b>.v<x|y|z>``      linear velocity of ``b`` relative to ``a``, in ``a`` (m/s)
``<a>~<b>.w<x|y|z>``      angular velocity of ``b`` relative to ``a``, in ``a`` (rad/s)
========================  ======================================================

One pose and one twist per unordered pair of task frames (4.6). The file's
key-value metadata ``wbc_studio.demo`` holds ``{"version", "pairs", "nq", "nv"}``.
Contexts and labels live in the session database, not in the file.
"""

from __future__ import annotations

import io
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .errors import InvalidInput

FILE_VERSION = 1
META_KEY = b"wbc_studio.demo"
_FRAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")
POSE_AXES = ("px", "py", "pz", "rx", "ry", "rz")
TWIST_AXES = ("vx", "vy", "vz", "wx", "wy", "wz")


@dataclass(frozen=True, eq=False)
class DemoArrays:
    """The time series of one demonstration.

    Attributes:
        t: sample times (s), shape (N,), strictly increasing.
        q: configurations, shape (N, nq).
        qd: velocities, shape (N, nv).
        pairs: the frame pairs ``(a, b)``, P of them.
        poses: relative poses ``[p, log R]`` of b in a, shape (N, P, 6) (m, rad).
        twists: relative twists ``[v, ω]`` of b in a, shape (N, P, 6) (m/s, rad/s).

    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    pairs: tuple[tuple[str, str], ...]
    poses: np.ndarray
    twists: np.ndarray

    def __post_init__(self) -> None:
        t = np.ascontiguousarray(self.t, dtype=float)
        q = np.ascontiguousarray(self.q, dtype=float)
        qd = np.ascontiguousarray(self.qd, dtype=float)
        poses = np.ascontiguousarray(self.poses, dtype=float)
        twists = np.ascontiguousarray(self.twists, dtype=float)
        pairs = tuple((str(a), str(b)) for a, b in self.pairs)
        if t.ndim != 1 or t.size < 2:
            raise InvalidInput("t", f"needs shape (N,) with N >= 2, got {t.shape}")
        n = t.size
        if q.ndim != 2 or q.shape[0] != n:
            raise InvalidInput("q", f"needs shape ({n}, nq), got {q.shape}")
        if qd.ndim != 2 or qd.shape[0] != n:
            raise InvalidInput("qd", f"needs shape ({n}, nv), got {qd.shape}")
        for a, b in pairs:
            for f in (a, b):
                if not _FRAME.match(f):
                    raise InvalidInput("pairs", f"invalid frame name {f!r}")
            if a == b:
                raise InvalidInput("pairs", f"pair ({a}, {b}) relates a frame to itself")
        if len(set(pairs)) != len(pairs):
            raise InvalidInput("pairs", "duplicate frame pairs")
        for name, arr in (("poses", poses), ("twists", twists)):
            if arr.shape != (n, len(pairs), 6):
                raise InvalidInput(name, f"needs shape ({n}, {len(pairs)}, 6), got {arr.shape}")
        for name, arr in (("t", t), ("q", q), ("qd", qd), ("poses", poses), ("twists", twists)):
            if not np.all(np.isfinite(arr)):
                raise InvalidInput(name, "contains NaN or infinite values")
        if not np.all(np.diff(t) > 0):
            raise InvalidInput("t", "must be strictly increasing")
        for name, value in (("t", t), ("q", q), ("qd", qd), ("poses", poses), ("twists", twists)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "pairs", pairs)

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.t.size)

    @property
    def duration(self) -> float:
        """Recorded duration (s)."""
        return float(self.t[-1] - self.t[0])

    def equals(self, other: DemoArrays) -> bool:
        """Whether both hold the same pairs and bit-identical arrays."""
        return self.pairs == other.pairs and all(
            np.array_equal(getattr(self, k), getattr(other, k))
            for k in ("t", "q", "qd", "poses", "twists")
        )

    def to_json(self) -> dict:
        """Return a JSON-able dict of lists (pairs as ``"a~b"``)."""
        return {
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "qd": self.qd.tolist(),
            "pairs": [f"{a}~{b}" for a, b in self.pairs],
            "poses": self.poses.tolist(),
            "twists": self.twists.tolist(),
        }

    @classmethod
    def from_json(cls, d: dict) -> DemoArrays:
        """Inverse of :meth:`to_json`; bad fields raise :class:`InvalidInput`."""
        if not isinstance(d, dict):
            raise InvalidInput("demonstration", "expected an object")
        for key in ("t", "q", "qd", "pairs", "poses", "twists"):
            if key not in d:
                raise InvalidInput(key, "missing")
        pairs = []
        for p in d["pairs"]:
            if not isinstance(p, str) or p.count("~") != 1:
                raise InvalidInput("pairs", f"expected 'a~b', got {p!r}")
            pairs.append(tuple(p.split("~")))
        arrays = {}
        for key in ("t", "q", "qd", "poses", "twists"):
            try:
                arrays[key] = np.asarray(d[key], dtype=float)
            except (TypeError, ValueError) as exc:
                raise InvalidInput(key, f"not a numeric array ({exc})") from None
        n = arrays["t"].shape[0] if arrays["t"].ndim == 1 else 0
        for key in ("poses", "twists"):
            if arrays[key].size == 0 and not pairs:
                arrays[key] = arrays[key].reshape(n, 0, 6)
        return cls(pairs=tuple(pairs), **arrays)

    # -- columns -----------------------------------------------------------------------
    def columns(self) -> dict[str, np.ndarray]:
        """Return the named columns of the file, in file order."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        cols.update({f"q.{i}": self.q[:, i] for i in range(self.q.shape[1])})
        cols.update({f"qd.{i}": self.qd[:, i] for i in range(self.qd.shape[1])})
        for k, (a, b) in enumerate(self.pairs):
            cols.update({f"{a}~{b}.{ax}": self.poses[:, k, j] for j, ax in enumerate(POSE_AXES)})
            cols.update({f"{a}~{b}.{ax}": self.twists[:, k, j] for j, ax in enumerate(TWIST_AXES)})
        return cols

    def to_table(self) -> pa.Table:
        """Return the Arrow table with the documented columns and metadata."""
        meta = {
            "version": FILE_VERSION,
            "pairs": [list(p) for p in self.pairs],
            "nq": int(self.q.shape[1]),
            "nv": int(self.qd.shape[1]),
        }
        cols = self.columns()
        table = pa.table({k: pa.array(v, type=pa.float64()) for k, v in cols.items()})
        return table.replace_schema_metadata({META_KEY: json.dumps(meta).encode()})

    def to_parquet_bytes(self) -> bytes:
        """Return the Parquet file as bytes."""
        buf = io.BytesIO()
        pq.write_table(self.to_table(), buf, compression="zstd")
        return buf.getvalue()

    def to_csv(self) -> str:
        """Return the columns as CSV text (header row, full float precision)."""
        cols = self.columns()
        head = ",".join(cols)
        body = np.column_stack(list(cols.values()))
        lines = [head] + [",".join(repr(float(x)) for x in row) for row in body]
        return "\n".join(lines) + "\n"


def from_table(table: pa.Table) -> DemoArrays:
    """Rebuild :class:`DemoArrays` from an Arrow table written by :meth:`DemoArrays.to_table`.

    Raises:
        InvalidInput: missing metadata, unknown version or missing/extra columns.

    """
    raw = (table.schema.metadata or {}).get(META_KEY)
    if raw is None:
        raise InvalidInput("file", "not a wbc-studio demonstration (no metadata)")
    try:
        meta = json.loads(raw)
        version, nq, nv = int(meta["version"]), int(meta["nq"]), int(meta["nv"])
        pairs = tuple((str(a), str(b)) for a, b in meta["pairs"])
    except (ValueError, KeyError, TypeError) as exc:
        raise InvalidInput("file", f"bad demonstration metadata ({exc})") from None
    if version != FILE_VERSION:
        raise InvalidInput("file", f"demonstration file version {version} is not supported")
    expected = ["t"] + [f"q.{i}" for i in range(nq)] + [f"qd.{i}" for i in range(nv)]
    for a, b in pairs:
        expected += [f"{a}~{b}.{ax}" for ax in POSE_AXES + TWIST_AXES]
    if table.column_names != expected:
        raise InvalidInput("file", "columns do not match the documented layout")
    for name, typ in zip(table.schema.names, table.schema.types, strict=True):
        if typ != pa.float64():
            raise InvalidInput("file", f"column {name!r} is {typ}, expected double")
    data = np.column_stack([table.column(c).to_numpy(zero_copy_only=False) for c in expected])
    n = data.shape[0]
    i = 1
    q = data[:, i : i + nq]
    i += nq
    qd = data[:, i : i + nv]
    i += nv
    rest = data[:, i:].reshape(n, len(pairs), 12)
    return DemoArrays(
        t=data[:, 0], q=q, qd=qd, pairs=pairs, poses=rest[:, :, :6], twists=rest[:, :, 6:]
    )


def read_parquet(source: Path | bytes) -> DemoArrays:
    """Read a demonstration file (path or bytes).

    Raises:
        InvalidInput: the bytes are not a valid demonstration file.

    """
    try:
        if isinstance(source, bytes | bytearray):
            table = pq.read_table(io.BytesIO(source))
        else:
            table = pq.read_table(source)
    except (pa.ArrowException, OSError) as exc:
        raise InvalidInput("file", f"not a readable Parquet file ({exc})") from None
    return from_table(table)
