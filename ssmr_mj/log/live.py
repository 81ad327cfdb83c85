"""Live view: a run served over the Foxglove WebSocket protocol while it runs.

:class:`LiveServer` is a :class:`~ssmr_mj.log.mcap.sink.MessageSink` of the run's
``RunLogger``: every channel the log registers is advertised with the same topic and JSON
Schema, and every message the log writes is sent, as the same JSON bytes, to the clients
subscribed to it (Foxglove or Lichtblick: *Open connection*, *Foxglove WebSocket*,
``ws://127.0.0.1:8765``). It runs on ``foxglove-sdk`` (the ``live`` extra): its server
works in its own threads, so with no client connected a message costs one call that finds no
subscriber.

- Time: the server has the ``time`` capability and broadcasts each ``/tf`` message's
  simulation time, so the app's clock, plots and transforms run on simulation time, as when
  a log is opened.
- Messages written once (``/terrain``, ``/reference_path``, ``/robot``) are kept and sent
  again when a client subscribes to them later, so a client that connects mid-run still sees
  the ground, the path and the robot. They are sent from the run's thread with the next
  message, not from the server's callback.
- Channels: the run log's channels are advertised as soon as the server starts, before any
  client connects. foxglove-sdk 0.30 sends a channel's advertisement before it enters the
  channel in its table, so a client that subscribes at once to a channel added while it is
  connected can be refused ("unknown channel"); channels that exist when a client connects
  are not affected.
- Pacing: with ``speed`` (a factor of real time), :meth:`LiveServer.write` sleeps at each
  ``/tf`` until the wall clock has caught up with the simulation, so a person can watch; the
  default of :class:`LiveServer` is as fast as the run goes.
"""

from __future__ import annotations

import ipaddress
import json
import threading
import time
from collections.abc import Iterable, Mapping
from types import TracebackType
from typing import Any

from ssmr_mj.errors import ConfigError
from ssmr_mj.log.mcap import schemas
from ssmr_mj.log.run import EXTRA_CHANNELS

DEFAULT_HOST = "127.0.0.1"
"""Where ``ssmr run --live`` listens unless told otherwise: this machine only."""
DEFAULT_PORT = 8765
"""Foxglove's usual WebSocket port."""
LATCHED_TOPICS = frozenset({"/terrain", "/reference_path", "/robot"})
"""Topics written once whose last message a late subscriber is sent again."""
TIME_TOPIC = "/tf"
"""The topic whose messages set the broadcast time (and the pace)."""
RUN_LOG_CHANNELS: tuple[tuple[str, Mapping[str, Any]], ...] = tuple(
    (spec.topic, spec.schema) for spec in schemas.CHANNELS
) + tuple((topic, schema) for topic, schema, _ in EXTRA_CHANNELS)
"""(topic, JSON Schema) of every channel a run log registers: advertised from the start."""
EXTRA = "live"
"""The optional dependency set (``pip install 'ssmr-mj[live]'``) that brings foxglove-sdk."""


def parse_address(text: str, *, what: str = "--live") -> tuple[str, int]:
    """Returns (host, port) from ``HOST:PORT``, ``[IPv6]:PORT``, ``HOST`` or ``PORT``.

    The host must be an IP address or ``localhost``; the port 0-65535 (0: any free port).

    Raises:
        ConfigError: one line naming ``what`` and what is allowed.
    """
    allowed = "expected HOST:PORT, HOST or PORT (an IP address or localhost, port 0-65535)"
    text = text.strip()
    host, port_text = DEFAULT_HOST, str(DEFAULT_PORT)
    if text.startswith("["):
        inner, sep, rest = text[1:].partition("]")
        if not sep or (rest and not rest.startswith(":")):
            raise ConfigError(f"{what} {text!r}: {allowed}")
        host, port_text = inner, rest[1:] or port_text
    elif text.isdigit():
        port_text = text
    elif text.count(":") == 1:
        host, port_text = text.split(":")
    elif text:
        host = text
    if host != "localhost":
        try:
            ipaddress.ip_address(host)
        except ValueError:
            raise ConfigError(f"{what} {text!r}: host {host!r}: {allowed}") from None
    if not port_text.isdigit() or int(port_text) > 65535:
        raise ConfigError(f"{what} {text!r}: port {port_text!r}: {allowed}")
    return host, int(port_text)


def _import_foxglove() -> Any:
    try:
        import foxglove  # noqa: PLC0415 - optional: only ``--live`` needs it
    except ImportError:
        raise ConfigError(
            f"--live needs foxglove-sdk: install the '{EXTRA}' extra "
            f"(pip install 'ssmr-mj[{EXTRA}]')"
        ) from None
    return foxglove


STOP_GRACE_S = 0.3
"""How long a server with subscribers waits for its send queue before it stops, s."""


class _Listener:
    """Notes each new subscription (called from the server's threads)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.pending: set[int] = set()
        self.subscribed = threading.Event()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        """Queues the channel's kept message for sending again (see ``LiveServer.write``)."""
        with self.lock:
            self.pending.add(int(channel.id))
        self.subscribed.set()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        """Nothing to do: the server stops sending by itself."""


class LiveServer:
    """A Foxglove WebSocket server that mirrors a run log (a ``MessageSink``).

    Use it as a context manager around the run: it listens on entering and stops on leaving.

    Args:
        host: address to listen on (default this machine only).
        port: TCP port (0: any free port; :attr:`port` says which).
        speed: pace the run at this factor of real time (None: as fast as it goes).
        name: the server name clients show.
        channels: (topic, JSON Schema) advertised when the server starts (default: a run
            log's); the log's own registrations then find them there.

    Raises:
        ConfigError: foxglove-sdk is not installed (the ``live`` extra), ``speed`` is not
            positive, or the server cannot listen on ``host:port``.
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        *,
        speed: float | None = None,
        name: str = "ssmr-mj",
        channels: Iterable[tuple[str, Mapping[str, Any]]] = RUN_LOG_CHANNELS,
    ) -> None:
        if speed is not None and not speed > 0:
            raise ConfigError(f"live speed: must be > 0 (a factor of real time), got {speed}")
        self._foxglove = _import_foxglove()
        self.host, self.port, self.speed, self.name = host, int(port), speed, name
        self._context: Any = None
        self._server: Any = None
        self._preset = tuple(channels)
        self._channels: dict[str, Any] = {}
        self._schemas: dict[str, dict[str, Any]] = {}
        self._by_id: dict[int, str] = {}
        self._latched: dict[str, tuple[int, bytes]] = {}
        self._listener = _Listener()
        self._wall0: float | None = None

    # -- lifecycle ---------------------------------------------------------------------------

    def start(self) -> LiveServer:
        """Starts listening (idempotent); :attr:`port` is then the bound port."""
        if self._server is not None:
            return self
        fg = self._foxglove
        self._context = fg.Context()
        try:
            self._server = fg.start_server(
                name=self.name,
                host=self.host,
                port=self.port,
                capabilities=[fg.Capability.Time],
                server_listener=self._listener,
                context=self._context,
            )
        except RuntimeError as error:
            raise ConfigError(
                f"--live {self.host}:{self.port}: cannot listen there ({error})"
            ) from None
        self.port = int(self._server.port)
        for topic, schema in self._preset:
            self.add_channel(topic, schema)
        return self

    def stop(self) -> None:
        """Stops the server (idempotent); connected clients see it close.

        With a client subscribed it first waits ``STOP_GRACE_S``: foxglove-sdk queues each
        client's messages and sends them from a background task (its ``WebSocketServer``
        docs, "Buffering"), so stopping at once can drop the run's last messages, its final
        status on ``/events`` (tests/log/test_live.py missed it 2 times in 25 under load).
        """
        if self._server is not None:
            if self._listener.subscribed.is_set():
                time.sleep(STOP_GRACE_S)
            self._server.stop()
            self._server = None

    def __enter__(self) -> LiveServer:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.stop()

    @property
    def url(self) -> str:
        """The address a client opens, ``ws://HOST:PORT``."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def wait_for_subscriber(self, timeout_s: float) -> bool:
        """Waits until some client subscribes to some channel; returns whether one did."""
        return self._listener.subscribed.wait(timeout_s)

    # -- the MessageSink ---------------------------------------------------------------------

    def add_channel(self, topic: str, schema: Mapping[str, Any]) -> None:
        """Advertises ``topic`` with its JSON Schema (as the log registers it).

        A topic already advertised with the same schema is kept (see the module docstring);
        with another schema it is advertised anew.
        """
        if self._schemas.get(topic) == dict(schema):
            return
        if topic in self._channels:
            self._channels.pop(topic).close()
        fg = self._foxglove
        data = json.dumps(dict(schema), separators=(",", ":")).encode()
        channel = fg.Channel(
            topic,
            schema=fg.Schema(
                name=str(schema["title"]), encoding=schemas.SCHEMA_ENCODING, data=data
            ),
            message_encoding=schemas.MESSAGE_ENCODING,
            context=self._context,
        )
        self._channels[topic] = channel
        self._schemas[topic] = dict(schema)
        self._by_id[int(channel.id())] = topic

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """Sends one message to its subscribers (paces and broadcasts time on ``/tf``)."""
        if self._listener.pending:
            self._resend_latched()
        if topic in LATCHED_TOPICS:
            self._latched[topic] = (t_ns, data)
        self._channels[topic].log(data, log_time=t_ns)
        if topic == TIME_TOPIC:
            if self.speed is not None:
                self._pace(t_ns)
            if self._server is not None:
                self._server.broadcast_time(t_ns)

    def _resend_latched(self) -> None:
        with self._listener.lock:
            ids, self._listener.pending = self._listener.pending, set()
        for channel_id in ids:
            topic = self._by_id.get(channel_id)
            if topic in self._latched:
                t_ns, data = self._latched[topic]
                self._channels[topic].log(data, log_time=t_ns)

    def _pace(self, t_ns: int) -> None:
        now = time.monotonic()
        if self._wall0 is None:
            self._wall0 = now - t_ns / 1e9 / self.speed
            return
        ahead = self._wall0 + t_ns / 1e9 / self.speed - now
        if ahead > 0:
            time.sleep(ahead)
