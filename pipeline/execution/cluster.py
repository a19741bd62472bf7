"""What bha needs from a dask cluster beyond dask itself: which scheduler a run uses (the command
line, the study file or ``DASK_SCHEDULER_ADDRESS``), how a client connects to one given by
address (:func:`connect`: the address parsed, probed for dask's handshake, connected under a
hard deadline, with TLS where the study gives it), and that every worker runs the client's code.

A part computed by a worker of another bha version, or of other simulation code, would carry the
client's code fingerprint without being that code's result. So before a run the client asks
every worker for its ``(version, kernel fingerprint)`` (:func:`check_workers`) and refuses the
cluster if one differs; every task also carries the client's identity and a worker of other
code refuses it (``pipeline.stages.simulate.compute_chunk``), which covers workers that join
after the check. Both refusals are :class:`ClusterError` (exit status 2), naming the workers.
Nothing here imports dask at module level.
"""

from __future__ import annotations

import functools
import os
import time


class ClusterError(RuntimeError):
    """A dask cluster this study cannot trust: a worker runs another version of bha or other
    simulation code (its parts would not be this code's results). The command exits with 2."""


@functools.lru_cache(maxsize=1)
def code_identity() -> tuple[str, str]:
    """This process's bha version and simulation-code fingerprint (what a worker must share with
    the client): ``(pipeline.__version__, provenance.code_fingerprint())``."""
    from .. import __version__
    from ..store.provenance import code_fingerprint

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
        from ..model.params import ConfigError
        from ..study.scheduler import check_scheduler

        try:
            return check_scheduler(value), SCHEDULER_VARIABLE
        except ValueError as exc:
            raise ConfigError(SCHEDULER_VARIABLE, str(exc), "the environment") from None
    return None, "execution.scheduler"


#: The longest dask handshake a probe reads (bytes): a scheduler's is under 100 bytes; a length
#: beyond this is a service that is not dask (a garbage length made dask allocate gigabytes).
MAX_HANDSHAKE_BYTES = 1 << 16


def probe_scheduler(address: str, timeout: float) -> str | None:
    """Why ``address`` (``tcp://host:port``) is not a dask scheduler, or None where it answers
    with dask's handshake within ``timeout`` s. A dask TCP server sends its handshake on connect:
    8 bytes of message length, 8 of frame count, 8 per frame length, then a msgpack mapping with
    ``compression`` and ``python``. Other schemes (tls://, ws://) are not probed here."""
    import socket
    import struct

    from distributed.comm.addressing import parse_address, parse_host_port

    scheme, location = parse_address(address)
    if scheme != "tcp":
        return None
    host, port = parse_host_port(location)
    deadline = time.monotonic() + timeout
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            data = b""
            while True:
                left = deadline - time.monotonic()
                if left <= 0:
                    return f"something listens there but sent no dask handshake within {timeout:g} s"
                sock.settimeout(left)
                try:
                    chunk = sock.recv(4096)
                except socket.timeout:
                    continue
                if not chunk:
                    return "the service closed the connection without a dask handshake"
                data += chunk
                if len(data) >= 8:
                    length = struct.unpack("<Q", data[:8])[0]
                    if not 16 <= length <= MAX_HANDSHAKE_BYTES:
                        return f"the service sent what dask cannot read (a message of {length} bytes announced)"
                    if len(data) >= 8 + length:
                        break
    except OSError as exc:
        return f"no dask scheduler answered within {timeout:g} s ({exc.strerror or type(exc).__name__})"
    try:
        import msgpack

        frames = struct.unpack("<Q", data[8:16])[0]
        start = 16 + 8 * frames
        handshake = msgpack.unpackb(data[start:8 + length], raw=False, strict_map_key=False)
    except Exception:  # any way the bytes are not dask's handshake
        return "the service sent what dask cannot read (not a dask handshake)"
    if not isinstance(handshake, dict) or "python" not in handshake:
        return "the service answered, but not with a dask handshake"
    return None


def connect(scheduler: str | None, workers: int | None, timeout: float = 10.0, named_by: str = "--scheduler",
            security=None):
    """A dask client: an existing cluster by address (refused in one line when dask cannot parse
    the address, when nothing answers as a dask scheduler within ``timeout`` seconds, or when
    the service there is not dask), or a LocalCluster on this machine."""
    from dask.distributed import Client, LocalCluster

    if scheduler:
        from ..model.params import ConfigError

        where = "command line" if named_by.startswith("--") else None

        def refuse(reason: str):
            return ConfigError(named_by, f"{scheduler}: {reason}", where)

        try:
            problem = probe_scheduler(scheduler, timeout)
        except (ValueError, TypeError) as exc:
            raise refuse(f"dask cannot parse this address ({one_line_text(exc)})") from None
        if problem is not None:
            raise refuse(problem)
        # the probe passed; the client's own connection still gets a hard deadline
        outcome: dict = {}

        def connect():
            try:
                outcome["client"] = Client(scheduler, timeout=timeout,
                                           **({"security": security} if security is not None else {}))
            except BaseException as exc:  # reported in this thread below
                outcome["error"] = exc

        import threading

        thread = threading.Thread(target=connect, name="bha-connect", daemon=True)
        thread.start()
        thread.join(timeout + 5.0)  # 5 s: dask's own timeout, then its cleanup
        if "client" in outcome:
            return outcome["client"], None
        exc = outcome.get("error")
        if exc is None:
            raise refuse(f"no dask scheduler answered within {timeout:g} s")
        if isinstance(exc, (ValueError, TypeError)):
            raise refuse(f"dask cannot parse this address ({one_line_text(exc)})") from None
        if isinstance(exc, (OSError, TimeoutError)):
            raise refuse(f"no dask scheduler answered within {timeout:g} s ({one_line_text(exc)})") from None
        raise refuse(f"the service is not a dask scheduler ({type(exc).__name__}: {one_line_text(exc)})") from None
    n_workers = workers or os.cpu_count() or 1
    # the dashboard on a free port of this machine only; its address is printed
    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0")
    return Client(cluster), cluster


def one_line_text(exc: BaseException) -> str:
    text = str(exc).strip()
    return (text.splitlines()[0] if text else type(exc).__name__)[:160]
