"""The live view: a run's messages streamed to Foxglove over its WebSocket protocol.

:class:`LiveSink` is a second destination of the formatter's messages (beside the MCAP
file): the ``foxglove`` SDK's WebSocket server (``foxglove-sdk`` 0.30; its subprotocol is
``foxglove.sdk.v1``), fed through a :class:`foxglove.Context` of its own so that nothing
else in the process logs into it. A topic becomes a channel on its first message.

- **Latched topics** (``latched=True``: ``/robot_description``, ``/tf_static``, written
  once at the start): the SDK keeps no per-channel history and its Python ``Client`` has
  no sink id to log to one client only, so the last latched message of a topic is logged
  again from the server's ``on_subscribe`` callback. Every subscriber of that topic then
  receives it once more (Foxglove keeps the newest one; nothing changes). A client that
  subscribes in the same instant as the message is first written may receive it twice.
- **Assets**: ``assets`` maps URIs (``package://example-robot-data/...DAE``) to local
  files, served through the SDK's asset handler (the ``assets`` capability, ``fetchAsset``)
  so that Foxglove loads the URDF's meshes from this process; an unknown URI is answered
  with an error. Without ``assets`` the capability is not advertised and Foxglove resolves
  ``package://`` itself (its ROS package path).
- **Time**: the ``time`` capability is advertised and the log time of the newest message
  is broadcast at most every :data:`TIME_PERIOD_NS` of log time, so Foxglove's clock is the
  robot's.
- **New topics**: the SDK (0.30) sends a channel's advertisement to the connected clients
  before it accepts their subscriptions to it; a client that subscribes at once may be
  told "Unknown channel ID" (and must subscribe again).
- **Loopback only** by default: the protocol has no authentication. A host other than
  ``127.0.0.1``, ``::1`` or ``localhost`` is refused unless ``allow_remote=True``.

The SDK runs its servers on one tokio runtime per process, started with the first server
and kept until exit; its threads do not survive ``fork``. A :class:`LiveSink` is made in
the process that writes the messages; one made in a process forked after another sink had
started the runtime raises :class:`LiveViewError` instead of serving nothing.
"""

from __future__ import annotations

import ipaddress
import logging
import os
import socket
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType

import foxglove
from foxglove.websocket import Capability, ChannelView, Client, ServerListener, WebSocketServer

from orchestrator.logging.log_batch import LogWriterError

log = logging.getLogger(__name__)

#: the longest log time between two ``time`` broadcasts [ns] (20 Hz of robot time)
TIME_PERIOD_NS = 50_000_000
#: messages buffered per client before the oldest is dropped (the SDK's default is 1024)
BACKLOG = 4096
#: the longest wait in :meth:`LiveSink.close` for the SDK to release the port [s]
RELEASE_S = 5.0
_LOOPBACK_NAMES = ("localhost",)

#: the process that started the SDK's runtime (None: not started by a LiveSink)
_runtime_pid: int | None = None


class LiveViewError(LogWriterError):
    """The live view could not start: the port is taken, or the host is refused."""


def port_is_free(host: str, port: int) -> bool:
    """Whether ``host:port`` can be bound (nothing listens on it)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the SDK's listener
        try:
            probe.bind((host, port))
        except OSError:
            return False
    return True


def check_port(port: int, host: str = "127.0.0.1") -> None:
    """Fail early, in the process that starts a run, when ``host:port`` is taken.

    Raises:
        LiveViewError: something listens there (the message says what to do).
    """
    if not port_is_free(host, port):
        raise _in_use(host, port)


def _in_use(host: str, port: int) -> LiveViewError:
    return LiveViewError(
        f"live view: {host}:{port} is already in use (another run-task --live or a Foxglove "
        "bridge?); choose another port (--live PORT) or stop that server"
    )


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and a loopback address (``127.0.0.0/8``, ``::1``)."""
    if host in _LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:  # a host name: it may resolve to anything
        return False


class _Listener(ServerListener):
    """The server's callbacks: a subscription to a latched topic replays its message."""

    def __init__(self, sink: LiveSink) -> None:
        self._sink = sink

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self._sink._replay(channel.topic)


class LiveSink:
    """Serves the messages written to it to Foxglove clients, live.

    Args:
        port: the TCP port (0: a free one, see :attr:`port`); host: the address to bind
        (loopback unless ``allow_remote``); assets: URI -> local file served to clients
        (meshes); name: the server's name shown by Foxglove; allow_remote: accept a host
        that is not loopback (anyone who reaches it sees the run).

    Raises:
        LiveViewError: the port is in use or out of range, or the host is refused.
    """

    def __init__(
        self,
        port: int,
        host: str = "127.0.0.1",
        assets: Mapping[str, Path] | None = None,
        name: str = "baxter-pbd",
        *,
        allow_remote: bool = False,
    ) -> None:
        global _runtime_pid
        if not 0 <= port <= 65535:
            raise LiveViewError(f"live view: expected a port in 0..65535, got {port}")
        if not (allow_remote or is_loopback(host)):
            raise LiveViewError(
                f"live view: refusing to listen on {host!r}: the live view has no "
                "authentication; allowed hosts: 127.0.0.1, ::1, localhost (pass "
                "allow_remote=True to serve other machines)"
            )
        if _runtime_pid is not None and _runtime_pid != os.getpid():
            raise LiveViewError(
                f"live view: the foxglove SDK's runtime was started in process {_runtime_pid}"
                " before this one was forked from it, and its threads do not survive fork; "
                "start the live view in a process that has not inherited it"
            )
        self._host = host
        self._assets = {uri: Path(path) for uri, path in (assets or {}).items()}
        self._context = foxglove.Context()
        self._channels: dict[str, foxglove.Channel] = {}
        self._latched: dict[str, tuple[int, bytes]] = {}
        self._lock = threading.Lock()  # a latched message: its write against its replay
        self._next_time_ns = 0
        try:
            self._server: WebSocketServer | None = foxglove.start_server(
                name=name,
                host=host,
                port=port,
                capabilities=[Capability.Time],
                server_listener=_Listener(self),
                asset_handler=self._asset if self._assets else None,
                context=self._context,
                message_backlog_size=BACKLOG,
            )
        except RuntimeError as err:
            if "in use" in str(err):
                raise _in_use(host, port) from err
            raise LiveViewError(f"live view: cannot listen on {host}:{port}: {err}") from err
        _runtime_pid = os.getpid()
        self._port = self._server.port
        log.info("live view on ws://%s:%d", host, self._port)

    @property
    def port(self) -> int:
        """The port the server listens on (the one picked when asked for port 0)."""
        return self._port

    def write(
        self,
        topic: str,
        schema_name: str,
        schema_encoding: str,
        schema_data: bytes,
        message_encoding: str,
        log_time_ns: int,
        data: bytes,
        latched: bool = False,
    ) -> None:
        """Send one message to the topic's subscribers (nothing once closed).

        Args:
            schema_name, schema_encoding, schema_data, message_encoding: the topic's schema
            and encoding (``"jsonschema"``, ``"json"``), taken from its first message;
            log_time_ns: the message's log time [ns]; data: the encoded message;
            latched: a later subscriber still receives this topic's last message.
        """
        server = self._server
        if server is None:
            return
        channel = self._channels.get(topic)
        if channel is None:
            schema = foxglove.Schema(name=schema_name, encoding=schema_encoding, data=schema_data)
            channel = self._channels[topic] = foxglove.Channel(
                topic, schema=schema, message_encoding=message_encoding, context=self._context
            )
        if latched:
            with self._lock:
                self._latched[topic] = (log_time_ns, data)
                channel.log(data, log_time=log_time_ns)
        else:
            channel.log(data, log_time=log_time_ns)
        if log_time_ns >= self._next_time_ns:
            server.broadcast_time(log_time_ns)
            self._next_time_ns = log_time_ns + TIME_PERIOD_NS

    def close(self) -> None:
        """Stop the server (its clients are disconnected) and close the channels."""
        server, self._server = self._server, None
        if server is None:
            return
        try:
            server.stop()  # not under the lock: a replay waiting for it would never end
        finally:
            channels, self._channels = self._channels, {}
            for channel in channels.values():
                channel.close()
        # the SDK's stop waits for the connections' tasks, not for the one that listens
        deadline = time.monotonic() + RELEASE_S
        while not port_is_free(self._host, self._port):
            if time.monotonic() > deadline:
                log.warning("live view: %s:%d still taken after closing", self._host, self._port)
                break
            time.sleep(0.002)
        log.info("live view on %s:%d stopped", self._host, self._port)

    def __enter__(self) -> LiveSink:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    # -- the server's callbacks (on its threads) ----------------------------------------
    def _replay(self, topic: str) -> None:
        """A client subscribed to ``topic``: log its latched message again, if any."""
        with self._lock:
            latched = self._latched.get(topic)
            channel = self._channels.get(topic)
            if latched is None or channel is None or self._server is None:
                return
            log_time_ns, data = latched
            channel.log(data, log_time=log_time_ns)

    def _asset(self, uri: str) -> bytes | None:
        """The file behind ``uri`` (None: unknown or unreadable, an error to the client)."""
        path = self._assets.get(uri)
        if path is None:
            log.debug("live view: unknown asset %s", uri)
            return None
        try:
            return path.read_bytes()
        except OSError as err:
            log.warning("live view: asset %s: cannot read %s: %s", uri, path, err)
            return None
