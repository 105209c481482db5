"""Connecting to a named Dask scheduler, with every failure refused in one line within seconds.

Dask's client handles a wrong endpoint badly: an HTTP server's reply is read as a frame length
(``HTTP/1.0`` → a 3 EiB allocation) and a server that accepts and stays silent keeps it waiting
for minutes. So before the client connects, :func:`probe` opens a plain TCP connection and reads
the greeting a Dask scheduler sends at once on every new connection (``distributed.comm.core``:
the listener writes its handshake first): an 8-byte little-endian message length, then the frames
of a small msgpack map with the keys ``compression``, ``python`` and ``pickle-protocol``. Anything
else — connection refused, no answer, other bytes — raises :class:`SchedulerError` naming the
address and what answered. ``tls://`` and other schemes are only checked for a listening TCP port.
"""

from __future__ import annotations

import contextlib
import logging
import socket
import time
from collections.abc import Iterator
from typing import Any

#: Seconds for the TCP connection and then for the greeting (each); with the client's own
#: connection this keeps any refusal under the 15 s the docs promise (docs/faults.md).
PROBE_TIMEOUT_S = 4.0
#: A Dask handshake is about 60 bytes; a length beyond this is not one.
MAX_HANDSHAKE_BYTES = 1 << 16
_HANDSHAKE_KEYS = (b"pickle-protocol", b"compression")
#: How long to gather the rest of a greeting that is not Dask's, for the message.
PREVIEW_WAIT_S = 0.2
DEFAULT_PORT = 8786


class SchedulerError(ValueError):
    """A scheduler address that is empty, malformed, unreachable or not a Dask scheduler."""


def _host_port(address: str) -> tuple[str, str, int]:
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, loc = parse_address(address)
        host, port = parse_host_port(loc, default_port=DEFAULT_PORT)
    except (ValueError, TypeError) as exc:
        raise SchedulerError(f"Dask scheduler address {address!r}: {exc} (e.g. tcp://host:8786)") from None
    return scheme, host, int(port)


def _recv_upto(sock: socket.socket, n: int, deadline: float) -> bytes:
    """Up to ``n`` bytes, whatever arrived by ``deadline`` (monotonic) or before the peer closed."""
    data = b""
    while len(data) < n:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            break
        sock.settimeout(remaining)
        try:
            chunk = sock.recv(n - len(data))
        except TimeoutError:
            break
        if not chunk:
            break
        data += chunk
    return data


def _preview(data: bytes) -> str:
    """What a server sent, for a message: its text (control bytes as dots) or its first bytes in hex."""
    text = data[:40].decode("latin-1").strip("\r\n\t\x00 ")
    printable = "".join(c if c.isprintable() else "." for c in text)
    return repr(printable) if sum(c.isalnum() for c in printable) >= len(printable) / 2 else data[:16].hex(" ")


def probe(address: str, timeout_s: float = PROBE_TIMEOUT_S) -> str:
    """Checks that ``address`` is a Dask scheduler (module doc); returns it with its scheme."""
    if not address.strip():
        raise SchedulerError("the Dask scheduler address is empty (give tcp://host:8786, or no --scheduler)")
    address = address.strip()
    scheme, host, port = _host_port(address)
    if scheme == "inproc":
        return address
    where = f"{host}:{port}"
    try:
        sock = socket.create_connection((host, port), timeout=timeout_s)
    except socket.gaierror as exc:
        raise SchedulerError(f"Dask scheduler {address!r}: unknown host {host!r} ({exc.strerror})") from None
    except ConnectionRefusedError:
        raise SchedulerError(f"Dask scheduler {address!r}: nothing listens at {where} (connection refused)") from None
    except TimeoutError:
        raise SchedulerError(f"Dask scheduler {address!r}: no answer from {where} within {timeout_s:g} s") from None
    except OSError as exc:
        raise SchedulerError(f"Dask scheduler {address!r}: cannot connect to {where} ({exc.strerror})") from None
    with sock:
        if scheme != "tcp":
            return address
        deadline = time.monotonic() + timeout_s
        try:
            head = _recv_upto(sock, 8, deadline)
            n = int.from_bytes(head, "little") if len(head) == 8 else -1
            if 0 < n <= MAX_HANDSHAKE_BYTES:
                body = _recv_upto(sock, n, deadline)
            else:  # not a length: what else it sent, for the message
                body = _recv_upto(sock, 32, min(deadline, time.monotonic() + PREVIEW_WAIT_S)) if head else b""
        except OSError as exc:
            raise SchedulerError(f"Dask scheduler {address!r}: {where} dropped the connection ({exc})") from None
    if not head:
        raise SchedulerError(
            f"{where} accepted the connection but sent no Dask handshake within {timeout_s:g} s (a scheduler "
            f"greets at once; an HTTP or other server waits for a request): not a Dask scheduler (its port is "
            f"{DEFAULT_PORT} by default)"
        )
    if len(body) != n or not any(k in body for k in _HANDSHAKE_KEYS):
        raise SchedulerError(
            f"{where} answered {_preview(head + body)}, not a Dask handshake: not a Dask scheduler "
            f"(its port is {DEFAULT_PORT} by default)"
        )
    return address if "://" in address else f"tcp://{address}"


def connect(address: str, timeout_s: float) -> Any:
    """A ``distributed.Client`` on the scheduler at ``address`` after :func:`probe`."""
    from dask.distributed import Client

    address = probe(address, min(timeout_s, PROBE_TIMEOUT_S))
    try:
        return Client(address, timeout=timeout_s)
    except (OSError, TimeoutError) as exc:
        raise SchedulerError(f"Dask scheduler {address!r}: no connection within {timeout_s:g} s ({exc})") from None


@contextlib.contextmanager
def quiet_logs() -> Iterator[None]:
    """Silences log records (a lost scheduler makes Dask's client log tracebacks while it tries to
    reconnect, on loggers whose levels Dask's configuration sets one by one): the command line
    reports what happened in one line of its own. For the command line only; it is process-wide."""
    previous = logging.root.manager.disable
    logging.disable(logging.CRITICAL)
    try:
        yield
    finally:
        logging.disable(previous)
