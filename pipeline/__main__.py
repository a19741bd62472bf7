"""``python -m pipeline`` is the ``bha`` command."""

from .entry import run

raise SystemExit(run())
