"""Files with provenance: Parquet tables written atomically and verified when read, digests,
and the one-line error that names a file.

Every Parquet file carries, in its metadata key ``bha``, its ``kind``, its provenance and the
digest of its content as a reader sees it (:func:`frame_digest`); :func:`read_table` verifies the
footer, Parquet's page checksums and that digest, so a truncated, corrupt, foreign or edited file
is named in one line (:class:`StoreError`) instead of surfacing as a traceback.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.fs as pafs
import pyarrow.parquet as pq

from .atomic import atomic_path, write_atomic
from .errors import StoreError, display_path

#: Metadata key of the provenance document in every Parquet file the project writes.
METADATA_KEY = b"bha"

#: Version of the on-disk format; a file written with another version is not reused.
FORMAT_VERSION = 2

#: The most bytes a table file bha reads may have. Its largest are results parts (about 1 kB per
#: member, at most a few thousand members a part) and the design (181 bytes per realization in
#: memory, 10^7 realizations at the most the machine can hold): 4 GiB is far beyond both, and
#: stops a link to an endless device long before memory does.
MAX_TABLE_BYTES = 4 << 30

_FILE_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a named pipe"), (stat.S_ISCHR, "a character device"),
               (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def file_problem(path: str | Path, max_bytes: int = MAX_TABLE_BYTES) -> str | None:
    """Why bha will not read ``path`` (in words), or None for a regular file of at most
    ``max_bytes``. Judged by ``os.stat`` (a link by what it points to), which never blocks: a named
    pipe or a device is refused before anything opens it, so no stage hangs on one or reads an
    endless one."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        return "does not exist"
    except OSError as exc:
        return f"cannot be read ({exc.strerror or type(exc).__name__})"
    if not stat.S_ISREG(info.st_mode):
        what = next((words for test, words in _FILE_KINDS if test(info.st_mode)), "not a regular file")
        return f"is {what}, not a regular file" + (" (a link to it)" if os.path.islink(path) else "")
    if info.st_size > max_bytes:
        return f"is {info.st_size:,} bytes, more than the {max_bytes:,} bha reads from such a file"
    return None

def _sha(*chunks: bytes) -> str:
    digest = hashlib.sha256()
    for chunk in chunks:
        digest.update(chunk)
    return digest.hexdigest()[:16]


def json_digest(value: Any) -> str:
    """Digest of a JSON-able value, independent of key order."""
    return _sha(json.dumps(_jsonable(value), sort_keys=True).encode())


def frame_digest(frame: pd.DataFrame) -> str:
    """Digest of a table's content: column names, dtypes and every value, row by row."""
    signature = json.dumps([[str(c), str(t)] for c, t in zip(frame.columns, frame.dtypes)]).encode()
    values = pd.util.hash_pandas_object(frame, index=False).to_numpy().tobytes() if len(frame.columns) else b""
    return _sha(signature, values)


def file_digest(path: Path) -> str:
    return _sha(Path(path).read_bytes())


def design_hash(design: pd.DataFrame, simulation: dict, base_params: dict) -> str:
    """A digest of everything that decides the results: the design rows, the simulation
    settings and the base BHA parameters (not the execution or analysis options)."""
    digest = hashlib.sha256()
    digest.update(pd.util.hash_pandas_object(design, index=False).to_numpy().tobytes())
    digest.update(json.dumps(simulation, sort_keys=True).encode())
    digest.update(json.dumps(base_params, sort_keys=True, default=str).encode())
    return digest.hexdigest()[:16]


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return None if not np.isfinite(value) else float(value)
    return value if isinstance(value, (int, str)) or value is None else str(value)


def write_table(frame: pd.DataFrame, path: str | Path, metadata: dict, units: dict[str, str] | None = None) -> str:
    """Write ``frame`` to ``path`` atomically with ``metadata`` and its content digest; ``units``
    (column -> unit, :mod:`pipeline.reference.data_dictionary`) go into each field's Parquet metadata under
    ``unit`` (``pyarrow.parquet.read_schema(path).field(name).metadata``). The digest is of the
    values only: a unit changes no digest.

    The file is written under a temporary name in the same folder, flushed to disk and
    renamed into place, so a reader sees either the old file or the whole new one. Returns
    the content digest (of the table as a reader will see it).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pandas(frame, preserve_index=False)
    digest = frame_digest(table.to_pandas())
    if units:
        fields = [f.with_metadata({**(f.metadata or {}), b"unit": units[f.name].encode()}) if f.name in units else f
                  for f in table.schema]
        table = table.cast(pa.schema(fields, metadata=table.schema.metadata))
    document = {**metadata, "format": FORMAT_VERSION, "digest": digest}
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           METADATA_KEY: json.dumps(_jsonable(document)).encode()})
    with atomic_path(path, fsync=True) as temporary:
        pq.write_table(table, temporary, compression="zstd", write_page_checksum=True)
    return digest


def read_metadata(path: str | Path) -> dict:
    """The ``bha`` metadata document of a Parquet file (empty if it has none); OSError for what
    is not a regular file (:func:`file_problem`)."""
    problem = file_problem(path)
    if problem is not None:
        raise OSError(f"{display_path(Path(path))} {problem}")
    schema = pq.read_schema(path)
    raw = (schema.metadata or {}).get(METADATA_KEY)
    return json.loads(raw) if raw else {}


def read_table(path: str | Path, kind: str, remedy: str | None = None) -> tuple[pd.DataFrame, dict]:
    """Read and verify a table written by :func:`write_table`; return (frame, metadata).

    Raises :class:`StoreError` naming ``path`` when it is missing, not a file, not Parquet
    (truncated, corrupt), not of ``kind``, of another format version, or when its content no
    longer matches its digest.
    """
    path = Path(path)
    meta = inspect_table(path, kind, remedy)
    try:
        frame = pq.read_table(path, page_checksum_verification=True).to_pandas()
    except (OSError, pa.ArrowException, ValueError) as exc:
        raise StoreError(path, f"is unreadable ({_reason(exc)})", remedy) from None
    if frame_digest(frame) != meta.get("digest"):
        raise StoreError(path, "does not match its content digest (edited or corrupt)", remedy)
    return frame, meta


@dataclass(frozen=True)
class TableSet:
    """Tables of one kind and one schema, verified, as one frame.

    ``frame`` holds every file's rows in the order of ``paths``; ``spans[path] = (start, stop)``
    are that file's rows and ``metadata[path]`` its ``bha`` document. A file's rows are exactly
    the frame :func:`read_table` returns for it (its content digest is checked on them)."""

    frame: pd.DataFrame
    paths: tuple[Path, ...]
    spans: dict[Path, tuple[int, int]]
    metadata: dict[Path, dict]

    def table(self, path: Path) -> pd.DataFrame:
        """One file's rows, indexed 0..n-1 as :func:`read_table` gives them."""
        start, stop = self.spans[path]
        return self.frame.iloc[start:stop].reset_index(drop=True)


#: How the parts of a set are read: Parquet with its page checksums verified.
_PARQUET = ds.ParquetFileFormat(default_fragment_scan_options=ds.ParquetFragmentScanOptions(
    page_checksum_verification=True))


def _footer(fragment: ds.ParquetFileFragment, kind: str) -> tuple[pa.Schema, dict] | None:
    """One file's Arrow schema and ``bha`` document, from its footer (which the fragment keeps for
    the scan), or None for anything unusual (which :func:`read_table` then names)."""
    try:
        schema = fragment.physical_schema
        raw = (schema.metadata or {}).get(METADATA_KEY)
        meta = json.loads(raw) if raw else {}
    except (OSError, pa.ArrowException, ValueError):
        return None
    if meta.get("kind") != kind or meta.get("format") != FORMAT_VERSION:
        return None
    return schema, meta


def _scan(fragments: list[ds.ParquetFileFragment], schema: pa.Schema) -> tuple[pa.Table, list[int]] | None:
    """The rows of ``fragments`` as one Arrow table (one ``pyarrow.dataset`` of the files, read in
    their order) and each file's row count; None when a file does not read."""
    position = {fragment.path: index for index, fragment in enumerate(fragments)}
    rows, batches = [0] * len(fragments), []
    try:
        dataset = ds.FileSystemDataset(fragments, schema, _PARQUET)
        for tagged in dataset.scanner().scan_batches():  # in the files' order, each batch with its file
            rows[position[tagged.fragment.path]] += tagged.record_batch.num_rows
            batches.append(tagged.record_batch)
        return pa.Table.from_batches(batches, schema=schema), rows
    except (OSError, pa.ArrowException, ValueError):
        return None


def read_tables(paths, kind: str) -> tuple[TableSet, list[Path]]:
    """Read and verify many tables written by :func:`write_table` at once.

    The files (distinct paths) that share the most common schema come back as one
    :class:`TableSet`, read as one ``pyarrow.dataset`` of their fragments (:func:`_scan`; each
    footer is read once), concatenated once (one contiguous Arrow buffer per column, not one chunk
    per file) and hashed once: each file's digest is checked on its own rows, which is
    :func:`frame_digest` of that file alone because a row's hash depends only on that row.

    Returns the set and the files left out of it (unreadable, another kind or schema, or a file
    whose rows do not verify in the set): read those with :func:`read_table`, which names what
    is wrong with each or verifies it alone.
    """
    paths = [Path(p) for p in paths]
    unusual = [path for path in paths if file_problem(path) is not None]  # never opened: read_table names them
    paths = [path for path in paths if path not in unusual]
    local = pafs.LocalFileSystem()
    fragments = [_PARQUET.make_fragment(str(path), filesystem=local) for path in paths]
    footers = [_footer(fragment, kind) for fragment in fragments]
    schemas: dict[pa.Schema, list[int]] = {}
    for index, footer in enumerate(footers):
        if footer is not None:
            schemas.setdefault(footer[0].remove_metadata(), []).append(index)
    members = max(schemas.values(), key=len) if schemas else []
    left_out = [path for index, path in enumerate(paths) if index not in set(members)]
    schema = footers[members[0]][0] if members else None  # its pandas metadata restores the frame's dtypes
    scanned = _scan([fragments[i] for i in members], schema) if members else None
    if members and scanned is None:  # a file whose pages do not read: the set without it (each file alone)
        unreadable = [i for i in members if _scan([fragments[i]], schema) is None]
        left_out += [paths[i] for i in unreadable]
        members = [i for i in members if i not in unreadable]
        scanned = _scan([fragments[i] for i in members], schema) if members else None
    left_out += unusual
    if not members or scanned is None:
        return TableSet(pd.DataFrame(), (), {}, {}), left_out + [paths[i] for i in members]
    joined_table, counts = scanned
    frame = joined_table.replace_schema_metadata(schema.metadata).combine_chunks().to_pandas()
    signature = json.dumps([[str(c), str(t)] for c, t in zip(frame.columns, frame.dtypes)]).encode()
    row_hashes = pd.util.hash_pandas_object(frame, index=False).to_numpy() if len(frame.columns) else None
    keep = np.zeros(len(frame), dtype=bool)
    kept: list[Path] = []
    spans, metadata = {}, {}
    start = kept_rows = 0  # the file's first row in the joined frame, and in the frame kept
    for index, count in zip(members, counts):
        meta = footers[index][1]
        stop = start + count
        values = row_hashes[start:stop].tobytes() if row_hashes is not None else b""
        if _sha(signature, values) == meta.get("digest"):
            keep[start:stop] = True
            kept.append(paths[index])
            spans[paths[index]] = (kept_rows, kept_rows + count)
            metadata[paths[index]] = meta
            kept_rows += count
        else:
            left_out.append(paths[index])
        start = stop
    if not keep.all():
        frame = frame[keep].reset_index(drop=True)
    return TableSet(frame, tuple(kept), spans, metadata), left_out


def joined(frames: list[pd.DataFrame]) -> pd.DataFrame:
    """The frames one after the other (``pd.concat``, a fresh index), every column in one
    buffer: ``pd.concat`` keeps a string column as one Arrow chunk per frame, and every row
    selection then pays per chunk (the simulate stage's sequential plan, replayed after each
    round on the results so far: 7.9 s on the design review's 912 parts against 2.0 s on one
    buffer). The values and dtypes are those of ``pd.concat``."""
    frame = pd.concat(frames, ignore_index=True)
    return pa.Table.from_pandas(frame, preserve_index=False).combine_chunks().to_pandas()


def inspect_table(path: str | Path, kind: str, remedy: str | None = None) -> dict:
    """The metadata of a table file, checked for existence, readability, kind and version."""
    path = Path(path)
    problem = file_problem(path)
    if problem is not None:
        raise StoreError(path, problem, remedy)
    try:
        meta = read_metadata(path)
    except (OSError, pa.ArrowException, ValueError) as exc:
        raise StoreError(path, f"is unreadable ({_reason(exc)})", remedy) from None
    if meta.get("kind") != kind:
        found = meta.get("kind")
        raise StoreError(path, f"is not a {kind} file written by bha" + (f" (it holds {found})" if found else ""), remedy)
    if meta.get("format") != FORMAT_VERSION:
        raise StoreError(path, f"was written by another version of bha (format {meta.get('format')}, "
                         f"this one reads {FORMAT_VERSION})", remedy)
    return meta


def _reason(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    text = text if len(text) <= 120 else text[:117] + "..."
    return f"truncated or not Parquet: {text}"


def written_by_bha(path: Path, kind: str) -> bool:
    """Whether ``path`` carries the metadata bha writes for a table of ``kind`` (an unreadable or
    foreign file does not)."""
    try:
        return read_metadata(path).get("kind") == kind
    except Exception:  # any unreadable file is simply not bha's
        return False


def remove_unusable(path: Path) -> None:
    """Delete a file the caller has proven unusable (the caller says why). Anything that is
    not a plain file (a folder, say) is never removed: it is refused by name."""
    if path.is_symlink() or (path.exists() and not path.is_file()):
        what = "is a link" if path.is_symlink() else (file_problem(path) or "is not a file")
        raise StoreError(path, f"{what}, which bha does not remove",
                         "remove it (bha removes only files it can prove unusable)")
    path.unlink(missing_ok=True)


def write_text_atomic(path: Path, text: str) -> Path:
    """Write a text file under a temporary name, flush it, make it readable by all (0644) and
    rename it into place (:func:`pipeline.store.atomic.write_atomic`)."""
    return write_atomic(path, text, fsync=True, mode=0o644)


# ------------------------------------------------------------------------------------------
# Files outside a study: `bha trajectory`
# ------------------------------------------------------------------------------------------
def write_trajectory_file(path, trajectory: pd.DataFrame, params, settings, summary: dict, phase_source: dict) -> Path:
    """A ``bha trajectory`` file: the table plus parameters, derived quantities and summary."""
    metadata = {
        "kind": "trajectory",
        "params": params.to_dict(),
        "derived": asdict(params.derived),
        "settings": asdict(settings),
        "summary": summary,
        "phases": phase_source,
    }
    write_table(trajectory, path, metadata)
    return Path(path)


def read_trajectory_file(path: str | Path) -> tuple[pd.DataFrame, dict]:
    """Read a ``bha trajectory`` file and its metadata, verified."""
    return read_table(path, "trajectory", "write it with `bha trajectory`")
