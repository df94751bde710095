"""A TCP proxy in front of the live view's Foxglove server that lets clients of the older subprotocol name in.

Why: foxglove-sdk 0.30's WebSocket server accepts only the subprotocol ``foxglove.sdk.v1``; a client that
offers only the older ``foxglove.websocket.v1`` (Lichtblick up to at least 1.21, older Foxglove Studio,
roslibjs-foxglove) gets ``HTTP 400 ... Missing expected sec-websocket-protocol header``. The Foxglove team
states that ``foxglove.sdk.v1`` is, for now, the same protocol as ``foxglove.websocket.v1`` under a new name
(github.com/foxglove/foxglove-sdk discussions #1131; Lichtblick PR #819 added the new name for that reason),
so renaming the offer is enough.

:class:`SubprotocolProxy` listens on the user's host and port; for each connection it reads the HTTP
upgrade request (at most ``MAX_HEADER_BYTES`` within ``HANDSHAKE_S``, else the connection is dropped) and,
where the client offers ``foxglove.websocket.v1`` and not ``foxglove.sdk.v1``, renames the offer, forwards
it to the server (an internal loopback port) and renames the server's ``Sec-WebSocket-Protocol:
foxglove.sdk.v1`` back, so the client sees the protocol it asked for (the handshake's
``Sec-WebSocket-Accept`` depends on the key only, RFC 6455 section 4.2.2). Any other request passes
unchanged. Then it copies bytes both ways until both sides are done. Every connection has its own daemon
threads (the accepting thread never reads a handshake), so a slow or silent client holds up no one; at
most ``MAX_CONNECTIONS`` are open at once. A client that stops reading stops its copying thread, the
server's writes to it then stall and the server drops that client's oldest queued messages, as without
the proxy.
"""

from __future__ import annotations

import socket
import threading
import time

LEGACY, CURRENT = b"foxglove.websocket.v1", b"foxglove.sdk.v1"
MAX_HEADER_BYTES = 16 * 1024  # an upgrade request (or the server's answer) longer than this is dropped
HANDSHAKE_S = 5.0  # how long a client has to send its upgrade request (and the server to answer it)
MAX_CONNECTIONS = 64  # connections open at once; more are closed at once
ACCEPT_POLL_S = 0.1  # how often the accepting thread looks whether the proxy is closing
CHUNK = 65536


class SubprotocolProxy:
    """Listens on ``(host, port)`` (bound here: OSError if it cannot be) and relays each connection to
    the ``upstream`` (host, port) given to :meth:`start`; :meth:`close` shuts every connection down."""

    def __init__(self, host: str, port: int):
        self.upstream: tuple[str, int] | None = None
        self._listener = _bind(host, port)
        self.port = self._listener.getsockname()[1]
        self._closing = threading.Event()
        self._lock = threading.Lock()
        self._connections: set[_Connection] = set()
        self._accepter = threading.Thread(target=self._accept, name="live view proxy", daemon=True)

    def start(self, upstream: tuple[str, int]) -> SubprotocolProxy:
        self.upstream = upstream
        self._accepter.start()
        return self

    def close(self, wait: float = 1.0) -> None:
        """Stop accepting (the port is free again), shut down every connection and wait at most ``wait``
        seconds for their threads to end (each closes its own sockets); calling it again does no harm."""
        self._closing.set()
        if self._accepter.is_alive():
            self._accepter.join(max(wait, 2 * ACCEPT_POLL_S))
        else:
            self._listener.close()  # never started (or already closed: a no-op)
        with self._lock:
            connections = list(self._connections)
        for connection in connections:
            connection.shutdown()
        deadline = time.monotonic() + wait
        for connection in connections:
            connection.thread.join(max(0.0, deadline - time.monotonic()))

    @property
    def connections(self) -> int:
        with self._lock:
            return len(self._connections)

    def _accept(self) -> None:
        self._listener.settimeout(ACCEPT_POLL_S)
        try:
            while not self._closing.is_set():
                try:
                    client, _ = self._listener.accept()
                except TimeoutError:
                    continue
                except OSError:
                    break
                with self._lock:
                    if self._closing.is_set() or len(self._connections) >= MAX_CONNECTIONS:
                        client.close()
                        continue
                    connection = _Connection(self, client)
                    self._connections.add(connection)
                connection.thread.start()
        finally:
            self._listener.close()

    def _forget(self, connection: _Connection) -> None:
        with self._lock:
            self._connections.discard(connection)


class _Connection:
    """One client: its handshake, then two copying directions (this thread: server -> client)."""

    def __init__(self, proxy: SubprotocolProxy, client: socket.socket):
        self.proxy, self.client, self.server = proxy, client, None
        self._lock = threading.Lock()  # the sockets are shut down from any thread, closed by this one only
        self._closed = False
        self.thread = threading.Thread(target=self._run, name="live view proxy connection", daemon=True)

    def shutdown(self) -> None:
        """Wake this connection's threads (a blocked send or receive returns) and end both directions."""
        with self._lock:
            if not self._closed:
                for sock in (self.client, self.server):
                    _shutdown(sock, socket.SHUT_RDWR)

    def _run(self) -> None:
        try:
            self._relay()
        except OSError:
            pass  # a side went away, a handshake was dropped or the proxy is closing: nothing to report
        finally:
            with self._lock:
                self._closed = True
                for sock in (self.client, self.server):
                    if sock is not None:
                        sock.close()
            self.proxy._forget(self)

    def _relay(self) -> None:
        deadline = time.monotonic() + HANDSHAKE_S
        request, rest = _read_header(self.client, deadline)
        if request is None:
            return  # too long, too slow or cut short: dropped
        renamed = _offers(request, LEGACY) and not _offers(request, CURRENT)
        if renamed:
            request = _rename_protocol(request, LEGACY, CURRENT)
        deadline = time.monotonic() + HANDSHAKE_S  # the server's turn: connected to and answering in as long
        self.client.settimeout(HANDSHAKE_S)  # for sending it the answer
        server = socket.create_connection(self.proxy.upstream, timeout=HANDSHAKE_S)
        with self._lock:
            self.server = server
            if self.proxy._closing.is_set():
                return
        server.sendall(request + rest)
        if renamed:
            response, rest = _read_header(server, deadline)
            if response is None:
                return
            self.client.sendall(_rename_protocol(response, CURRENT, LEGACY) + rest)
        self.client.settimeout(None)
        server.settimeout(None)
        upward = threading.Thread(target=self._copy, args=(self.client, server), daemon=True,
                                  name="live view proxy connection (client -> server)")
        upward.start()
        self._copy(server, self.client)
        upward.join()

    def _copy(self, src: socket.socket, dst: socket.socket) -> None:
        """Copy until ``src`` ends, then end ``dst``'s writing half (the other direction carries on); on a
        failure end both directions."""
        try:
            while data := src.recv(CHUNK):
                dst.sendall(data)
            _shutdown(dst, socket.SHUT_WR)
        except OSError:
            self.shutdown()


def _bind(host: str, port: int) -> socket.socket:
    """A listening socket on the first of ``host``'s addresses that binds (``[::1]`` is ``::1``; ``""`` is
    every interface); ``socket.create_server`` sets SO_REUSEADDR on POSIX only, where it never lets two
    listeners share a port."""
    error: OSError | None = None
    for family, _, _, _, address in socket.getaddrinfo(host.strip("[]") or None, port, type=socket.SOCK_STREAM,
                                                       flags=socket.AI_PASSIVE):
        try:
            return socket.create_server(address, family=family)
        except OSError as exc:
            error = exc
    raise error or OSError(f"no address for {host!r}")


def _read_header(sock: socket.socket, deadline: float) -> tuple[bytes | None, bytes]:
    """An HTTP header block (through its blank line) and what came after it; None if it is longer than
    MAX_HEADER_BYTES, is not complete by ``deadline`` or the peer closes first."""
    buf = b""
    while (end := buf.find(b"\r\n\r\n")) < 0:
        if len(buf) > MAX_HEADER_BYTES:
            return None, b""
        left = deadline - time.monotonic()
        if left <= 0:
            return None, b""
        sock.settimeout(left)
        try:
            chunk = sock.recv(4096)
        except TimeoutError:
            return None, b""
        if not chunk:
            return None, b""
        buf += chunk
    if end + 4 > MAX_HEADER_BYTES:
        return None, b""
    return buf[:end + 4], buf[end + 4:]


def _protocol_lines(lines: list[bytes]):
    """Index, name and value of each ``Sec-WebSocket-Protocol`` header line (names are case-insensitive)."""
    for i, line in enumerate(lines[1:], 1):
        name, colon, value = line.partition(b":")
        if colon and name.strip().lower() == b"sec-websocket-protocol":
            yield i, name, value


def _offers(header: bytes, protocol: bytes) -> bool:
    """Whether the header block's Sec-WebSocket-Protocol lines (comma-separated tokens) name ``protocol``."""
    return any(protocol in (t.strip() for t in value.split(b","))
               for _, _, value in _protocol_lines(header.split(b"\r\n")))


def _rename_protocol(header: bytes, old: bytes, new: bytes) -> bytes:
    """The header block with the subprotocol token ``old`` renamed ``new`` in its Sec-WebSocket-Protocol lines."""
    lines = header.split(b"\r\n")
    for i, name, value in list(_protocol_lines(lines)):
        lines[i] = name + b": " + b", ".join(new if t.strip() == old else t.strip() for t in value.split(b","))
    return b"\r\n".join(lines)


def _shutdown(sock: socket.socket | None, how: int) -> None:
    if sock is not None:
        try:
            sock.shutdown(how)
        except OSError:
            pass  # not connected (any more)
