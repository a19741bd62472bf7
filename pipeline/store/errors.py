"""The store's errors and how it names a file: no numpy, pandas or pyarrow, so that the command
line can catch them and print paths without importing the store's machinery."""

from __future__ import annotations

from pathlib import Path


class StoreError(Exception):
    """A file of a study that is missing, unreadable, foreign or out of date.

    The message is one line: the file (relative to the project), what is wrong with it and,
    where one exists, the command that brings it up to date.
    """

    def __init__(self, path: str | Path, problem: str, remedy: str | None = None):
        self.path, self.problem, self.remedy = display_path(path), problem, remedy
        super().__init__(f"{self.path}: {problem}" + (f": {remedy}" if remedy else ""))


class StudyLocked(StoreError):
    """Another process holds the study lock."""


def display_path(path: str | Path) -> str:
    """``path`` relative to the current directory (the project root) where it lies inside it."""
    path = Path(path)
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)
