"""The ``bha`` command's entry point: the environment checked and the imports guarded before the
command line is parsed.

What this is for: ``pipeline.cli.commands`` imports numba (through the model), which reads
``NUMBA_NUM_THREADS`` at import and fails with a long traceback on a bad value, and a Ctrl-C
during those imports would print one too. Here both are one line, with the exit statuses of
:mod:`pipeline.cli.commands` (2 bad input, 130 interrupted).
"""

from __future__ import annotations

import os
import sys

#: Exit statuses (as pipeline.cli.commands has them; that module is not imported yet when these apply).
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def environment_problem(environ=os.environ) -> str | None:
    """What is wrong with the environment for numba, in words, or None."""
    threads = environ.get("NUMBA_NUM_THREADS")
    if threads is not None and threads.strip() != "":
        try:
            count = int(threads)
        except ValueError:
            count = 0
        if count < 1:
            return f"NUMBA_NUM_THREADS: must be a positive integer (the kernel's thread count), got {threads!r}"
    return None


def run() -> int:
    """``bha``: check, import, then :func:`pipeline.cli.commands.main`."""
    problem = environment_problem()
    if problem is not None:
        print(f"bha: error: {problem}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        from .commands import main
    except KeyboardInterrupt:
        print("bha: interrupted while starting; nothing was run", file=sys.stderr)
        return EXIT_INTERRUPTED
    return main()


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(run())
