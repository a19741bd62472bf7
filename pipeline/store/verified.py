"""Verified reads kept by file identity: each file a store reads is read and verified once.

A stage scans the results more than once (a sequential design: held, then complete) and reads
each verified file once. :class:`VerifiedReads` keeps what :func:`~pipeline.store.files.read_table`
returned for a file, by its *identity* (path, kind, inode, size, modification time), and the
sets of files read together (:func:`~pipeline.store.files.read_tables`: one frame, one
contiguous column each) by the identities of their files; a file rewritten since has another
identity and is read again, so an edit is still caught. It serves the results room
(:class:`~pipeline.store.results.ResultParts`): its parts and their trajectory files.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .files import TableSet, read_table, read_tables


class VerifiedReads:
    """The files read and verified during one store's life, by file identity."""

    def __init__(self):
        self._verified: dict[tuple, tuple] = {}
        # the sets read together, by the identities of their files, and which set holds each file
        # identity
        self._table_sets: dict[tuple, TableSet] = {}
        self._in_set: dict[tuple, TableSet] = {}
        self._set_identity: dict[Path, tuple] = {}  # a file's identity when its set was read

    @staticmethod
    def identity(path: Path, kind: str) -> tuple | None:
        """A file's identity (path, kind, inode, size, modification time), or None if it is gone."""
        try:
            stat = Path(path).stat()
        except OSError:
            return None
        return (str(path), kind, stat.st_ino, stat.st_size, stat.st_mtime_ns)

    def read_set(self, paths: list[Path], kind: str) -> TableSet:
        """:func:`read_tables` of ``paths``, once per set of file identities for the life of
        this store; a file the set leaves out is read alone by :meth:`read`."""
        identities = [self.identity(path, kind) for path in paths]
        key = tuple(identity for identity in identities if identity is not None)
        if key not in self._table_sets:
            tables, _ = read_tables([identity[0] for identity in key], kind)
            self._table_sets[key] = tables
            for identity in key:
                if Path(identity[0]) in tables.spans:
                    self._in_set[identity] = tables
                    self._set_identity[Path(identity[0])] = identity
        return self._table_sets[key]

    def set_holding(self, identity: tuple | None) -> TableSet | None:
        """The set read together that holds the file of ``identity``, or None."""
        return self._in_set.get(identity)

    def identity_in_set(self, path: Path) -> tuple:
        """The identity ``path`` had when the set that holds it was read."""
        return self._set_identity[path]

    def read(self, path: Path, kind: str, remedy: str | None = None,
             key: tuple | None = None) -> tuple[pd.DataFrame, dict]:
        """:func:`read_table`, once per file identity (path, inode, size, modification time) for
        the life of this store, or its rows of a set read together (:meth:`read_set`); the
        frame returned may be shared: callers copy before they change it. ``key``: the identity
        the caller judged the file by (default: the file's identity now)."""
        key = key if key is not None else self.identity(path, kind)
        if key is None:
            return read_table(path, kind, remedy)  # names the missing file
        if key in self._in_set:
            tables = self._in_set[key]
            return tables.table(Path(path)), tables.metadata[Path(path)]
        if key not in self._verified:
            self._verified[key] = read_table(path, kind, remedy)
        return self._verified[key]
