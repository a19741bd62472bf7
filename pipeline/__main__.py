"""``python -m pipeline`` is the ``bha`` command."""

from .cli import main

raise SystemExit(main())
