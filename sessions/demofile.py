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

from .errors import InvalidInput, TooLarge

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


#: at most this many samples in one demonstration
MAX_SAMPLES = 1_800_000
#: at most this many decoded bytes (float64 values) in one demonstration file
MAX_DECODED_BYTES = 512 * 2**20
#: at most this many decoded bytes per byte of the file; a real recording compresses far
#: less, while a forged footer can declare millions of rows in a few bytes
MAX_DECODE_RATIO = 4096


@dataclass(frozen=True)
class DemoLayout:
    """What a demonstration file declares, read from its footer without its data.

    Attributes:
        nq: configuration size the metadata declares.
        nv: velocity size the metadata declares.
        pairs: the frame pairs the metadata declares.
        n_rows: number of rows the Parquet footer declares.
        n_columns: number of columns the Parquet footer declares.
    """

    nq: int
    nv: int
    pairs: tuple[tuple[str, str], ...]
    n_rows: int
    n_columns: int

    @property
    def expected_columns(self) -> list[str]:
        """The documented column names for this layout, in file order."""
        cols = ["t"] + [f"q.{i}" for i in range(self.nq)] + [f"qd.{i}" for i in range(self.nv)]
        for a, b in self.pairs:
            cols += [f"{a}~{b}.{ax}" for ax in POSE_AXES + TWIST_AXES]
        return cols


def _layout(meta_raw: bytes | None, n_rows: int, n_columns: int) -> DemoLayout:
    if meta_raw is None:
        raise InvalidInput("file", "not a wbc-studio demonstration (no metadata)")
    try:
        meta = json.loads(meta_raw)
        version, nq, nv = int(meta["version"]), int(meta["nq"]), int(meta["nv"])
        pairs = tuple((str(a), str(b)) for a, b in meta["pairs"])
    except (ValueError, KeyError, TypeError) as exc:
        raise InvalidInput("file", f"bad demonstration metadata ({exc})") from None
    if version != FILE_VERSION:
        raise InvalidInput("file", f"demonstration file version {version} is not supported")
    # The declared sizes must agree with the columns the file really has before any list
    # of column names (let alone any array) is built from them.
    for field, value in (("nq", nq), ("nv", nv)):
        if not 0 <= value <= n_columns:
            raise InvalidInput(
                "q" if field == "nq" else "qd",
                f"the metadata declares {field} = {value}, the file has {n_columns} columns",
            )
    declared = 1 + nq + nv + 12 * len(pairs)
    if declared != n_columns:
        raise InvalidInput(
            "file", f"the metadata declares {declared} columns, the file has {n_columns}"
        )
    return DemoLayout(nq=nq, nv=nv, pairs=pairs, n_rows=n_rows, n_columns=n_columns)


def check_layout(
    layout: DemoLayout, file_size: int, nq: int | None = None, nv: int | None = None
) -> None:
    """Check the declared sizes against the file's size and the robot's dimensions.

    Args:
        layout: what the file declares.
        file_size: the file's actual size (bytes).
        nq: the robot's configuration size; not checked when None.
        nv: the robot's velocity size; not checked when None.

    Raises:
        InvalidInput: sizes that do not fit the robot (field ``q`` or ``qd``).
        TooLarge: more rows or decoded bytes than the limits, or than the file's size
            can hold (field ``file``).
    """
    if nq is not None and layout.nq != nq:
        raise InvalidInput("q", f"has {layout.nq} columns, the robot has nq = {nq}")
    if nv is not None and layout.nv != nv:
        raise InvalidInput("qd", f"has {layout.nv} columns, the robot has nv = {nv}")
    if layout.n_rows > MAX_SAMPLES:
        raise TooLarge("file", f"declares {layout.n_rows} samples, at most {MAX_SAMPLES}")
    decoded = 8 * layout.n_rows * layout.n_columns
    if decoded > MAX_DECODED_BYTES:
        raise TooLarge("file", f"declares {decoded} bytes of values, at most {MAX_DECODED_BYTES}")
    if decoded > MAX_DECODE_RATIO * max(file_size, 1):
        raise TooLarge(
            "file",
            f"declares {layout.n_rows} rows x {layout.n_columns} columns "
            f"in a file of {file_size} bytes",
        )


def from_table(table: pa.Table) -> DemoArrays:
    """Rebuild :class:`DemoArrays` from an Arrow table written by :meth:`DemoArrays.to_table`.

    Raises:
        InvalidInput: missing metadata, unknown version or missing/extra columns.

    """
    raw = (table.schema.metadata or {}).get(META_KEY)
    layout = _layout(raw, table.num_rows, table.num_columns)
    return _arrays(table, layout)


def _arrays(table: pa.Table, layout: DemoLayout) -> DemoArrays:
    nq, nv, pairs = layout.nq, layout.nv, layout.pairs
    expected = layout.expected_columns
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


def read_parquet(source: Path | bytes, nq: int | None = None, nv: int | None = None) -> DemoArrays:
    """Read a demonstration file (path or bytes).

    The footer is read first: its declared rows, columns and sizes are checked
    (:func:`check_layout`) before any column is decoded.

    Args:
        source: the file's path or bytes.
        nq: the robot's configuration size; not checked when None.
        nv: the robot's velocity size; not checked when None.

    Raises:
        InvalidInput: the bytes are not a valid demonstration file, or its sizes do not
            fit the robot (field ``q`` or ``qd``).
        TooLarge: the declared sizes are over the limits or beyond the file's size.

    """
    try:
        if isinstance(source, bytes | bytearray):
            size = len(source)
            handle = pq.ParquetFile(pa.BufferReader(source))
        else:
            size = Path(source).stat().st_size
            handle = pq.ParquetFile(source)
        with handle:
            md = handle.metadata
            raw = (handle.schema_arrow.metadata or {}).get(META_KEY)
            layout = _layout(raw, md.num_rows, md.num_columns)
            check_layout(layout, size, nq, nv)
            table = handle.read()
    except (pa.ArrowException, OSError) as exc:
        raise InvalidInput("file", f"not a readable Parquet file ({exc})") from None
    return _arrays(table, layout)
