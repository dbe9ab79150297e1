"""Connect to a dask.distributed scheduler within a hard deadline (for the CLI).

``distributed.Client(address, timeout=...)`` bounds the TCP connect but not the protocol
handshake: a service that accepts and never answers hangs it for good, and one that
answers something else (an HTTP server) is read as a frame length (``MemoryError`` for
exabytes). So a plain TCP address is probed first — a scheduler speaks first on a new
connection, sending its handshake, a length-prefixed frame — and the client is then
created in a daemon thread joined with the remaining time.
"""

from __future__ import annotations

import socket
import struct
import threading
import time

#: Largest handshake frame a scheduler sends (it is a few hundred bytes).
MAX_HANDSHAKE = 1 << 24


class ConnectError(ValueError):
    """The scheduler cannot be reached or is not a dask scheduler (one-line message)."""


def probe(host: str, port: int, timeout: float) -> None:
    """Raise :class:`ConnectError` unless ``host:port`` answers like a dask scheduler."""
    deadline = time.monotonic() + timeout
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except OSError as exc:
        raise ConnectError(f"cannot connect: {exc.strerror or exc}") from None
    with sock:
        head = b""
        while len(head) < 8:
            left = deadline - time.monotonic()
            if left <= 0:
                raise ConnectError(
                    f"connected, but no dask handshake within {timeout:g} s (is it a dask "
                    "scheduler? raise --connect-timeout for a slow link)"
                )
            sock.settimeout(left)
            try:
                chunk = sock.recv(8 - len(head))
            except TimeoutError:
                continue
            except OSError as exc:
                raise ConnectError(f"connection failed: {exc.strerror or exc}") from None
            if not chunk:
                raise ConnectError("the service closed the connection: not a dask scheduler")
            head += chunk
    (size,) = struct.unpack("<Q", head)
    if not 0 < size <= MAX_HANDSHAKE:
        shown = head.decode("ascii", "replace").strip()
        raise ConnectError(
            f"the service does not speak the dask protocol (it answered {shown!r}...); "
            "pass the scheduler's address, e.g. tcp://host:8786"
        )


def connect(address: str, timeout: float):
    """A ``distributed.Client`` for ``address``, connected within ``timeout`` seconds.

    Raises
    ------
    ConnectError
        Not reachable, not a dask scheduler, or no complete connection in time.
    """
    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port

    start = time.monotonic()
    try:
        scheme, loc = parse_address(address)
    except ValueError as exc:
        raise ConnectError(f"not a scheduler address: {exc}") from None
    if scheme == "tcp":
        try:
            host, port = parse_host_port(loc)
        except (ValueError, TypeError) as exc:
            raise ConnectError(f"not a host:port address: {exc}") from None
        probe(host, int(port), timeout)
    box: dict = {}

    def run():
        try:
            box["client"] = Client(address, timeout=f"{timeout}s", set_as_default=True)
        except BaseException as exc:  # reported in the caller thread (MemoryError too)
            box["error"] = exc

    worker = threading.Thread(target=run, name="dask-connect", daemon=True)
    worker.start()
    worker.join(max(timeout - (time.monotonic() - start), 0.1) + 1.0)
    if worker.is_alive():
        raise ConnectError(f"no complete connection within {timeout:g} s")
    if "error" in box:
        exc = box["error"]
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise ConnectError(f"{type(exc).__name__}: {msg}"[:300]) from None
    return box["client"]
