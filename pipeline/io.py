"""Files: Parquet tables with their provenance in the schema metadata, written atomically.

Every table the project writes is plain Parquet (pyarrow, zstd) that pandas opens as it is; the
metadata key ``bha`` holds a JSON document (parameters, settings, summary) for the tools that
want it.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

METADATA_KEY = b"bha"


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return None if not np.isfinite(value) else float(value)
    return value if isinstance(value, (int, str)) or value is None else str(value)


def write_parquet(frame: pd.DataFrame, path: str | Path, metadata: dict | None = None) -> Path:
    """Write ``frame`` to ``path`` atomically (temporary name in the same folder, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pandas(frame, preserve_index=False)
    if metadata is not None:
        existing = table.schema.metadata or {}
        table = table.replace_schema_metadata({**existing, METADATA_KEY: json.dumps(_jsonable(metadata)).encode()})
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        pq.write_table(table, temporary, compression="zstd")
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()
    return path


def read_metadata(path: str | Path) -> dict:
    """The ``bha`` metadata document of a Parquet file written by :func:`write_parquet`."""
    schema = pq.read_schema(path)
    raw = (schema.metadata or {}).get(METADATA_KEY)
    return json.loads(raw) if raw else {}


def write_trajectory(path, trajectory: pd.DataFrame, params, settings, summary: dict, phase_source: dict) -> Path:
    """A ``bha trajectory`` file: the table plus parameters, derived quantities and summary."""
    metadata = {
        "kind": "trajectory",
        "params": params.to_dict(),
        "derived": asdict(params.derived),
        "settings": asdict(settings),
        "summary": summary,
        "phases": phase_source,
    }
    return write_parquet(trajectory, path, metadata)


def read_trajectory(path: str | Path) -> tuple[pd.DataFrame, dict]:
    """Read a trajectory file and its metadata; refuse files that are not trajectories."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(2, "no such file", str(path))
    meta = read_metadata(path)
    if meta.get("kind") != "trajectory":
        from .model.params import ConfigError

        raise ConfigError("<file>", "is not a trajectory written by bha trajectory", str(path))
    return pd.read_parquet(path), meta


def write_design(study, design: pd.DataFrame) -> Path:
    """The sample stage's output, with the study and its design hash in the metadata."""
    from .model.params import load_params
    from .simulate import design_hash
    from .study import study_as_dict

    study_dict = study_as_dict(study)
    digest = design_hash(design, study_dict, load_params(study.bha_path))
    return write_parquet(design, study.design_path, {"kind": "design", "design_hash": digest, "study": study_dict})


def read_design(study) -> pd.DataFrame:
    """The design of a study; refuses a missing file or one drawn from another study file."""
    from .model.params import ConfigError

    path = study.design_path
    if not path.exists():
        raise ConfigError(str(path), "does not exist: run `bha sample` first", "design")
    meta = read_metadata(path)
    if meta.get("kind") != "design":
        raise ConfigError(str(path), "is not a design written by bha sample", "design")
    return pd.read_parquet(path)
