"""Teaching sessions and their on-disk store.

A session is one teaching effort: robot, task frames, context schema,
demonstrations, fitted models, reproductions, optimization runs and jobs.
:class:`SessionStore` keeps them under a data directory (SQLite in WAL mode plus
one Parquet file per demonstration); :func:`export_session` and
:func:`import_session` move a whole session as one archive.
"""

from learning.context import ContextError, ContextSchema, ContextVariable

from .archive import Limits, export_session, import_session, validate_model_file
from .demofile import DemoArrays, read_parquet
from .errors import (
    ArchiveError,
    Conflict,
    Corrupt,
    InvalidInput,
    NotFound,
    StoreError,
    TooLarge,
)
from .migrations import SCHEMA_VERSION
from .store import (
    DemoInfo,
    JobInfo,
    ModelInfo,
    OptimizationRunInfo,
    ReproductionInfo,
    SessionInfo,
    SessionStore,
    TrashedDemo,
    frame_pairs,
)

__all__ = [
    "SCHEMA_VERSION",
    "ArchiveError",
    "Conflict",
    "ContextError",
    "ContextSchema",
    "ContextVariable",
    "Corrupt",
    "DemoArrays",
    "DemoInfo",
    "InvalidInput",
    "JobInfo",
    "Limits",
    "ModelInfo",
    "NotFound",
    "OptimizationRunInfo",
    "ReproductionInfo",
    "SessionInfo",
    "SessionStore",
    "StoreError",
    "TooLarge",
    "TrashedDemo",
    "export_session",
    "frame_pairs",
    "import_session",
    "read_parquet",
    "validate_model_file",
]
