"""A bounded JSON-over-HTTP POST: one wall-clock deadline for the whole exchange and a cap on the body.

``urllib``'s ``timeout`` bounds each socket read, not the request, so a server that drips a byte every
few seconds holds it forever, and ``resp.read()`` takes a body of any size. (The name lookup before
connecting is the system resolver's and is not bounded by the deadline: give an IP address or a local
name where that matters.) Here a timer shuts the
socket down at the deadline (which unblocks any read, in the headers or the body), the body is read
in chunks and refused past ``max_bytes``, and every way the exchange can fail — refused connection,
reset, a reply that is not HTTP, a short body, a non-200 status, bytes that are not UTF-8, text that
is not JSON — is one :class:`TransportError` saying which.
"""

from __future__ import annotations

import http.client
import json
import socket
import threading
import time
import urllib.parse

from rivervln.errors import RiverVLNError

CHUNK_BYTES = 64 * 1024


class TransportError(RiverVLNError):
    """The endpoint gave no usable JSON answer (network, protocol, size, deadline or decoding)."""


class _Watchdog:
    """Shuts the exchange's socket down at the deadline. It holds the socket itself: ``http.client``
    drops ``conn.sock`` once a response that closes the connection begins, while the response keeps
    reading from the same descriptor."""

    def __init__(self, seconds: float):
        self.sock: socket.socket | None = None
        self._timer = threading.Timer(seconds, self.fire)
        self._timer.daemon = True
        self._timer.start()

    def fire(self) -> None:
        if self.sock is not None:
            try:
                self.sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    def cancel(self) -> None:
        self._timer.cancel()


def _read_capped(resp: http.client.HTTPResponse, max_bytes: int) -> bytes:
    declared = resp.getheader("Content-Length")
    if declared is not None and declared.strip().isdigit() and int(declared) > max_bytes:
        raise TransportError(f"the answer declares {int(declared):,} bytes, over the {max_bytes:,}-byte cap")
    chunks, total = [], 0
    while True:
        chunk = resp.read1(CHUNK_BYTES)
        if not chunk:
            break
        total += len(chunk)
        if total > max_bytes:
            raise TransportError(f"the answer is over the {max_bytes:,}-byte cap")
        chunks.append(chunk)
    if resp.length:  # Content-Length promised more than arrived
        raise TransportError(f"the answer ended {resp.length:,} bytes short of its Content-Length")
    return b"".join(chunks)


def post_json(url: str, body: dict, headers: dict[str, str], *, deadline: float, max_bytes: int) -> object:
    """POST ``body`` as JSON to ``url`` and return the decoded JSON answer.

    ``deadline`` is a :func:`time.monotonic` instant by which the whole exchange (connect, send,
    headers, body) ends; ``max_bytes`` caps the answer's body. Raises :class:`TransportError`.
    """
    try:
        parts = urllib.parse.urlsplit(url)
        port = parts.port  # raises on a port that is not a number in 0-65535
    except ValueError as exc:
        raise TransportError(f"{url!r} is not a valid URL ({exc})") from None
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise TransportError(f"{url!r} is not an http(s) URL")
    remaining = deadline - time.monotonic()
    if remaining <= 0:
        raise TransportError("no time left before the deadline")
    cls = http.client.HTTPSConnection if parts.scheme == "https" else http.client.HTTPConnection
    conn = cls(parts.hostname, port, timeout=remaining)
    watchdog = _Watchdog(remaining)
    path = (parts.path or "/") + (f"?{parts.query}" if parts.query else "")
    try:
        conn.connect()
        watchdog.sock = conn.sock
        if time.monotonic() >= deadline:  # the watchdog fired during the connect
            watchdog.fire()
        conn.request("POST", path, body=json.dumps(body).encode(), headers=headers)
        resp = conn.getresponse()
        raw = _read_capped(resp, max_bytes)
        if resp.status != 200:
            raise TransportError(f"HTTP {resp.status}: {raw[:200].decode('utf-8', 'replace')!r}")
        return json.loads(raw.decode("utf-8"))
    except TransportError:
        if time.monotonic() >= deadline:
            raise TransportError(f"no complete answer within the deadline ({remaining:.1f} s)") from None
        raise
    except (OSError, http.client.HTTPException, UnicodeDecodeError, ValueError, RecursionError) as exc:
        if time.monotonic() >= deadline:
            raise TransportError(f"no complete answer within the deadline ({remaining:.1f} s)") from exc
        kind = {UnicodeDecodeError: "the answer is not UTF-8", json.JSONDecodeError: "the answer is not JSON",
                RecursionError: "the answer is nested too deeply"}.get(type(exc), "the exchange failed")
        raise TransportError(f"{kind}: {type(exc).__name__}: {str(exc)[:200]}") from exc
    finally:
        watchdog.cancel()
        conn.close()
