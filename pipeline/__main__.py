"""``python -m pipeline`` is the ``bha`` command."""

from .cli.entry import run

raise SystemExit(run())
