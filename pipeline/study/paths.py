"""Where the paths a study file names are resolved, and the folder they must stay in.

What this is for: a study names files by paths relative to the project (its ``bha:``, its
candidates' BHA files). :func:`project_root` is the project a command works in (the current
directory: commands, and DVC's stages, run from the repository root), and :func:`confined_path`
resolves a path from a config against it and refuses one that leaves the folder it belongs to
(an absolute path elsewhere, a ``..`` escape, a link out of it, a null byte) in one line naming
the key: the study's BHA files must lie in the project's ``configs/``.
"""

from __future__ import annotations

from pathlib import Path

from ..model.params import ConfigError, short_repr


def project_root() -> Path:
    """The project a command works in: the current directory (commands, and DVC's stages, run
    from the repository root). Config paths are resolved against it and confined to it."""
    return Path.cwd().resolve()


def confined_path(text: str, folder: Path, key: str, source: str | None = None) -> Path:
    """Resolve a path from a config relative to the project root and refuse anything outside
    ``folder`` (no absolute paths elsewhere, no ``..`` escapes)."""
    root = project_root()
    if "\0" in str(text):
        raise ConfigError(key, f"the path holds a null byte, got {short_repr(text)}", source)
    path = (root / text).resolve()
    if folder.resolve() not in path.parents:
        raise ConfigError(key, f"must name a file inside {folder.resolve().relative_to(root)}/, got {short_repr(text)}",
                          source)
    return path
