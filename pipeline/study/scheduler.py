"""The scheduler a study's simulate stage connects to: its address, and the TLS files of a
``tls://`` one, each checked before a connection is made.

What this is for: ``execution.scheduler`` (or ``--scheduler``, or ``DASK_SCHEDULER_ADDRESS``) is a
word bha knows (``threads``, ``synchronous``) or a dask address; :func:`check_scheduler` refuses
anything else in words. A study's ``execution.tls`` names the client's PEM files (the certificate
authority, the certificate and its private key). dask reads them only when the simulate stage
connects, and OpenSSL meets an encrypted private key with "Enter PEM pass phrase:" on the
terminal, a prompt dask's workers cannot answer. :func:`check_tls` builds the SSL context a
connection would build, now, and refuses a missing file, a file that is not PEM, a certificate
and key that do not belong together, or an encrypted key in one line naming the study key
(``execution.tls.<key>``); no prompt is ever shown. The section itself (its keys and how a path
is read) is :class:`pipeline.study.schema.Tls`.
"""

from __future__ import annotations

import re
from pathlib import Path

from ..model.params import ConfigError, short_repr


#: The schedulers bha knows by name; anything else must be a dask scheduler address.
SCHEDULER_WORDS = ("threads", "synchronous")
SCHEDULER_ADDRESS = re.compile(r"(tcp|tls|ws|wss|inproc|ucx)://\S+")  # fullmatch (a trailing newline fails)


def check_scheduler(value: str | None) -> str | None:
    """A scheduler word or address, or ValueError naming the allowed ones."""
    if value is None or value in SCHEDULER_WORDS or SCHEDULER_ADDRESS.fullmatch(value):
        return value
    raise ValueError(f"must be {' or '.join(repr(w) for w in SCHEDULER_WORDS)} or a dask scheduler address "
                     f"such as tcp://host:8786, got {short_repr(value)}")


def check_tls(tls, source: str | None = None) -> None:
    """Build the SSL context a connection would build, now, and refuse (ConfigError naming the
    key) a file that is missing, not PEM, or an encrypted private key: OpenSSL would stop at
    "Enter PEM pass phrase:" on a terminal, and dask's workers cannot be given a passphrase. No
    prompt is ever shown: the passphrase callback refuses instead. ``tls``: the study's
    ``execution.tls`` (:class:`pipeline.study.schema.Tls`); ``source``: the study file, for the
    message."""
    import ssl

    for key in ("ca_file", "cert", "key"):
        value = getattr(tls, key)
        if not Path(value).is_file():
            raise ConfigError(f"execution.tls.{key}", f"no such file: {short_repr(value)}", source)
    try:
        ssl.create_default_context(cafile=tls.ca_file)
    except (ssl.SSLError, OSError, ValueError) as exc:
        raise ConfigError("execution.tls.ca_file", f"{short_repr(tls.ca_file)} is not a PEM certificate "
                          f"authority ({_ssl_words(exc)})", source) from None

    class _Encrypted(Exception):
        pass

    def refuse_passphrase():
        raise _Encrypted

    try:
        ssl.create_default_context().load_cert_chain(certfile=tls.cert, keyfile=tls.key,
                                                     password=refuse_passphrase)
    except _Encrypted:
        raise ConfigError("execution.tls.key", f"{short_repr(tls.key)} is an encrypted private key (it asks for "
                          "a passphrase, which a dask client and its workers cannot be given): write it "
                          "unencrypted, e.g. `openssl pkey -in KEY -out KEY.plain`, readable by you only", source) from None
    except (ssl.SSLError, OSError, ValueError) as exc:
        raise ConfigError("execution.tls.key", f"{short_repr(tls.cert)} and {short_repr(tls.key)} are not a "
                          f"PEM certificate and its private key ({_ssl_words(exc)})", source) from None


def _ssl_words(exc: Exception) -> str:
    """An ssl error in a few words (its reason, e.g. PEM_LIB, KEY_VALUES_MISMATCH)."""
    return str(getattr(exc, "reason", None) or exc.__class__.__name__)
