"""The store's errors and how it names a file: no numpy, pandas or pyarrow, so that the command
line can catch them and print paths without importing the store's machinery."""

from __future__ import annotations

import os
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
    """``path`` relative to the current directory (the project root) where it lies inside it. A
    link is named as the link, not as what it points to (the name the user sees in the folder)."""
    path = Path(path)
    absolute, here = Path(os.path.abspath(path)), Path.cwd()
    for inside, base in ((absolute, Path(os.path.abspath(here))), (absolute.parent.resolve() / absolute.name,
                                                                    here.resolve())):
        try:
            return str(inside.relative_to(base))
        except ValueError:
            continue
    return str(path)
