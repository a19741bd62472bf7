"""What bha needs from a dask cluster beyond dask itself: which scheduler a run uses (the command
line, the study file or ``DASK_SCHEDULER_ADDRESS``), and that every worker runs the client's code.

A part computed by a worker of another bha version, or of other simulation code, would carry the
client's kernel fingerprint without being that code's result. So before a run the client asks
every worker for its ``(version, kernel fingerprint)`` (:func:`check_workers`) and refuses the
cluster if one differs; every task also carries the client's identity and a worker of other
code refuses it (``pipeline.stages.simulate.compute_chunk``), which covers workers that join
after the check. Both refusals are :class:`ClusterError` (exit status 2), naming the workers.
Nothing here imports dask at module level.
"""

from __future__ import annotations

import functools
import os


class ClusterError(RuntimeError):
    """A dask cluster this study cannot trust: a worker runs another version of bha or other
    simulation code (its parts would not be this code's results). The command exits with 2."""


@functools.lru_cache(maxsize=1)
def code_identity() -> tuple[str, str]:
    """This process's bha version and simulation-code fingerprint (what a worker must share with
    the client): ``(pipeline.__version__, provenance.code_fingerprint())``."""
    from . import __version__
    from .provenance import code_fingerprint

    return (__version__, code_fingerprint())


def _worker_identity() -> tuple[str, str]:
    """Run on every worker by :func:`check_workers` (``Client.run``)."""
    return code_identity()


def check_workers(client, expected: tuple[str, str]) -> int:
    """Refuse a cluster with a worker of other code (:class:`ClusterError`, naming every such
    worker and what it runs); returns the number of workers checked."""
    identities = client.run(_worker_identity)
    differ = {address: tuple(found) for address, found in identities.items() if tuple(found) != expected}
    if differ:
        listed = "; ".join(f"{address} runs bha {v} with kernel {k}" for address, (v, k) in sorted(differ.items()))
        raise ClusterError(f"{len(differ)} of {len(identities)} dask workers run other code than this client "
                           f"(bha {expected[0]}, kernel {expected[1]}): {listed}; install this checkout on them "
                           "(pip install of the same commit) and restart them")
    return len(identities)


def worker_address() -> str:
    """The address of the dask worker running the caller, or "in this process" outside one."""
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return "in this process"


#: The environment variable naming a dask scheduler (dask's own name for it).
SCHEDULER_VARIABLE = "DASK_SCHEDULER_ADDRESS"


def scheduler_address(given: str | None, from_study: str | None) -> tuple[str | None, str]:
    """Which scheduler a run uses and who named it: ``--scheduler``, else the study file's
    ``execution.scheduler``, else ``DASK_SCHEDULER_ADDRESS``, else None (a LocalCluster)."""
    if given is not None:
        return given, "--scheduler"
    if from_study is not None:
        return from_study, "execution.scheduler"
    value = os.environ.get(SCHEDULER_VARIABLE, "").strip()
    if value:
        from .model.params import ConfigError
        from .study.schema import check_scheduler

        try:
            return check_scheduler(value), SCHEDULER_VARIABLE
        except ValueError as exc:
            raise ConfigError(SCHEDULER_VARIABLE, str(exc), "the environment") from None
    return None, "execution.scheduler"
