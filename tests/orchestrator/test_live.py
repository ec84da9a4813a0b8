"""The live view: a run's messages served over the Foxglove WebSocket protocol.

The client here is written from the protocol (``websockets``), not from the SDK: text
frames are JSON ops (``serverInfo``, ``advertise``), binary frames start with an opcode
(0x01 message data: u32 subscription id, u64 log time [ns], payload; 0x02 time: u64;
0x04 fetch asset response: u32 request id, u8 status, u32 error length, error, data).
foxglove-sdk 0.30 names the protocol ``foxglove.sdk.v1`` (it refuses
``foxglove.websocket.v1`` with HTTP 400). Every wait is a bounded loop with a timeout; no
assertion depends on wall-clock durations.
"""

from __future__ import annotations

import asyncio
import inspect
import itertools
import json
import re
import socket
import struct
import subprocess
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed
from websockets.typing import Subprotocol

from orchestrator.logging import live
from orchestrator.logging.live import LiveSink, LiveViewError
from orchestrator.logging.log_batch import LogWriterError

from .conftest import cli, cli_env

SUBPROTOCOL = "foxglove.sdk.v1"
TIMEOUT_S = 60.0  # the bound of every wait (a shared, slow machine: generous)
TASK = Path(__file__).parent / "data" / "box_on_coaster.yaml"  # 3.25 s simulated
MESH_URI = "package://example-robot-data/robots/baxter_description/meshes/torso/base_link.DAE"
SCHEMA = json.dumps({"type": "object", "properties": {"k": {"type": "integer"}}}).encode()
LATCHED = ("/robot_description", "/tf_static")


@dataclass
class Frame:
    """One message data frame: its topic (by its subscription), log time and payload."""

    topic: str
    log_time_ns: int
    data: bytes


@dataclass
class FoxgloveClient:
    """A minimal client of the protocol: what it received, by kind."""

    ws: ClientConnection
    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[str, int] = field(default_factory=dict)  # topic -> channel id
    frames: list[Frame] = field(default_factory=list)
    times: list[int] = field(default_factory=list)
    assets: dict[int, tuple[int, str, bytes]] = field(default_factory=dict)
    statuses: list[str] = field(default_factory=list)  # the server's status messages
    closed: bool = False
    _topics: dict[int, str] = field(default_factory=dict)  # subscription id -> topic
    _next_id: int = 1

    @classmethod
    async def open(cls, port: int, alive: Callable[[], bool] = lambda: True) -> FoxgloveClient:
        """Connect (retrying while the server is not up yet, until ``TIMEOUT_S``)."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + TIMEOUT_S
        while True:
            try:
                ws = await connect(
                    f"ws://127.0.0.1:{port}",
                    subprotocols=[Subprotocol(SUBPROTOCOL)],
                    max_size=None,
                    max_queue=None,
                    open_timeout=TIMEOUT_S,
                )
                return cls(ws)
            except OSError:
                if loop.time() > deadline or not alive():
                    raise
                await asyncio.sleep(0.02)

    async def close(self) -> None:
        await self.ws.close()

    async def receive(self, timeout: float) -> None:
        """Take one frame (or notice the end of the connection)."""
        try:
            raw = await asyncio.wait_for(self.ws.recv(), timeout)
        except ConnectionClosed:
            self.closed = True
            return
        if isinstance(raw, str):
            op = json.loads(raw)
            if op["op"] == "serverInfo":
                self.server_info = op
            elif op["op"] == "advertise":
                self.channels.update({c["topic"]: c["id"] for c in op["channels"]})
            elif op["op"] == "status":
                self.statuses.append(op["message"])
                self._rejected(op["message"])
            return
        if raw[0] == 0x01:
            sub, ns = struct.unpack_from("<IQ", raw, 1)
            self.frames.append(Frame(self._topics[sub], ns, bytes(raw[13:])))
        elif raw[0] == 0x02:
            self.times.append(struct.unpack_from("<Q", raw, 1)[0])
        elif raw[0] == 0x04:
            request, status, n = struct.unpack_from("<IBI", raw, 1)
            error = bytes(raw[10 : 10 + n]).decode()
            self.assets[request] = (status, error, bytes(raw[10 + n :]))

    async def until(self, done: Callable[[], bool], what: str) -> None:
        """Receive until ``done()`` (AssertionError naming ``what`` after ``TIMEOUT_S``)."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + TIMEOUT_S
        while not done():
            left = deadline - loop.time()
            if left <= 0 or self.closed:
                raise AssertionError(f"no {what} within {TIMEOUT_S} s (closed: {self.closed})")
            try:
                await self.receive(left)
            except asyncio.TimeoutError:
                pass

    async def subscribe(self, topics: list[str]) -> None:
        """Subscribe to ``topics`` (advertised, not yet subscribed), in one op, in order."""
        subscriptions = []
        for topic in topics:
            sub, self._next_id = self._next_id, self._next_id + 1
            self._topics[sub] = topic
            subscriptions.append({"id": sub, "channelId": self.channels[topic]})
        await self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def _rejected(self, status: str) -> None:
        """The SDK sends a new channel's advertisement before it records it for the
        client, so a subscription sent at once may be refused ("Unknown channel ID: N"):
        forget it, to subscribe again (as Foxglove does when it reconnects)."""
        match = re.fullmatch(r"Unknown channel ID: (\d+)", status)
        if match is not None:
            topics = {c: t for t, c in self.channels.items()}
            topic = topics[int(match[1])]
            self._topics = {sub: t for sub, t in self._topics.items() if t != topic}

    @property
    def subscribed(self) -> set[str]:
        return set(self._topics.values())

    async def fetch_asset(self, uri: str, request: int) -> None:
        await self.ws.send(json.dumps({"op": "fetchAsset", "uri": uri, "requestId": request}))

    def received(self, topic: str) -> list[Frame]:
        return [f for f in self.frames if f.topic == topic]


@pytest.fixture(autouse=True)
def _no_thread_left() -> Iterator[None]:
    """Each test ends with no more Python threads than it started with. The SDK's runtime
    threads (started with its first server, kept for the process) are not counted: they
    show as ``_DummyThread`` once they have called into Python (its log, a callback)."""

    def ours() -> set[threading.Thread]:
        return {t for t in threading.enumerate() if not isinstance(t, threading._DummyThread)}

    before = ours()
    yield
    assert ours() <= before


def _write(sink: LiveSink, topic: str, ns: int, k: int, latched: bool = False) -> bytes:
    data = json.dumps({"k": k}).encode()
    sink.write(topic, "test.K", "jsonschema", SCHEMA, "json", ns, data, latched=latched)
    return data


def _refused(port: int) -> bool:
    """Whether nothing listens on ``port`` (a plain TCP connect is refused)."""
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=TIMEOUT_S):
            return False
    except ConnectionRefusedError:
        return True


# -- LiveSink --------------------------------------------------------------------------
def test_a_late_subscriber_gets_the_latched_message_then_every_message_in_order(
    tmp_path: Path,
) -> None:
    mesh = tmp_path / "base_link.DAE"
    mesh.write_bytes(b"<COLLADA>the torso</COLLADA>")
    with LiveSink(0, assets={MESH_URI: mesh}) as sink:
        assert sink.port > 0
        description = _write(sink, "/robot_description", 1_000, 0, latched=True)
        _write(sink, "/robot/joint_states", 1_000, 0)  # before anyone listens: not received
        _write(sink, "/tf", 1_000, 0)
        written = [("/robot_description", 1_000, description)]

        async def scenario() -> FoxgloveClient:
            client = await FoxgloveClient.open(sink.port)
            try:
                await client.until(lambda: len(client.channels) == 3, "advertisement")
                assert set(client.server_info["capabilities"]) >= {"time", "assets"}
                # the latched topic last: the SDK registers a subscription before it calls
                # on_subscribe, in the op's order, so its replay arriving says all are live
                await client.subscribe(["/robot/joint_states", "/tf", "/robot_description"])
                await client.until(lambda: bool(client.frames), "latched message")
                for k in range(1, 41):  # 0.01 s of log time apart: several time broadcasts
                    topic = "/robot/joint_states" if k % 3 else "/tf"
                    ns = 1_000 + k * 10_000_000
                    written.append((topic, ns, _write(sink, topic, ns, k)))
                await client.until(lambda: len(client.frames) == len(written), "messages")
                await client.fetch_asset(MESH_URI, 1)
                await client.fetch_asset("package://nowhere/mesh.DAE", 2)
                await client.until(lambda: len(client.assets) == 2, "asset responses")
                return client
            finally:
                await client.close()

        client = asyncio.run(scenario())
    assert [(f.topic, f.log_time_ns, f.data) for f in client.frames] == written
    assert client.assets[1] == (0, "", mesh.read_bytes())
    status, error, _ = client.assets[2]
    assert status == 1 and error  # an error status, with its text
    assert client.times and set(client.times) <= {ns for _, ns, _ in written} | {1_000}
    assert client.times == sorted(client.times)


def test_every_client_that_subscribes_to_a_latched_topic_receives_it() -> None:
    with LiveSink(0) as sink:
        data = _write(sink, "/tf_static", 5, 0, latched=True)

        async def join() -> FoxgloveClient:
            client = await FoxgloveClient.open(sink.port)
            try:
                await client.until(lambda: "/tf_static" in client.channels, "advertisement")
                assert "assets" not in client.server_info["capabilities"]  # none given
                await client.subscribe(["/tf_static"])
                await client.until(lambda: bool(client.frames), "latched message")
                return client
            finally:
                await client.close()

        for _ in range(2):
            client = asyncio.run(join())
            assert [(f.topic, f.log_time_ns, f.data) for f in client.frames] == [
                ("/tf_static", 5, data)
            ]


def test_a_second_sink_on_a_taken_port_raises_the_live_view_error() -> None:
    with LiveSink(0) as first:
        message = rf"live view: 127\.0\.0\.1:{first.port} is already in use .* choose another port"
        with pytest.raises(LiveViewError, match=message) as caught:
            LiveSink(first.port)
        assert isinstance(caught.value, LogWriterError)
        assert not _refused(first.port)  # the first one still serves


def test_close_stops_the_server_and_later_writes_are_ignored() -> None:
    sink = LiveSink(0)
    port = sink.port
    _write(sink, "/tf", 1, 0)
    sink.close()
    assert _refused(port)
    _write(sink, "/tf", 2, 1)  # the formatter may write after closing: nothing happens
    sink.close()  # twice is fine


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.10", "example.org"])
def test_a_host_that_is_not_loopback_is_refused_without_allow_remote(host: str) -> None:
    with pytest.raises(LiveViewError, match=rf"refusing to listen on '{host}'.*allow_remote"):
        LiveSink(0, host=host)


def test_a_port_out_of_range_is_refused() -> None:
    with pytest.raises(LiveViewError, match=r"expected a port in 0\.\.65535, got 70000"):
        LiveSink(70000)


def test_a_sink_in_a_process_forked_after_the_sdk_started_is_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(live, "_runtime_pid", -1)  # as if started by a parent process
    with pytest.raises(LiveViewError, match="do not survive fork"):
        LiveSink(0)


# -- a paced run -----------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _periods_ns(loaded: Any) -> dict[str, float]:
    """The topics sampled at a fixed rate -> their period [ns] (as the sampler rounds)."""
    rate = loaded.task.robot.rate_hz
    spec = loaded.task.logging
    tick_ns = 1e9 / rate
    every = max(1, round(rate / min(spec.telemetry_hz, rate)))
    world = max(1, round(rate / min(spec.world_hz, rate)))
    periods = {
        "/robot/joint_states": every * tick_ns,
        "/robot/right/ee_pose": every * tick_ns,
        "/robot/left/ee_pose": every * tick_ns,
        "/world/objects": world * tick_ns,
        "/robot/grippers": world * tick_ns,
    }
    if spec.links_hz > 0:
        periods["/tf"] = max(1, round(rate / min(spec.links_hz, rate))) * tick_ns
    return periods


def _watch(port: int, alive: Callable[[], bool]) -> FoxgloveClient:
    """Join a run's live view, subscribe to every channel as it is advertised, and take
    everything until the run ends (the server closes the connection)."""

    async def watch() -> FoxgloveClient:
        client = await FoxgloveClient.open(port, alive=alive)
        try:
            while not client.closed:
                new = set(client.channels) - client.subscribed
                if not set(client.channels) - set(LATCHED):  # the latched topics once the
                    new = set()  # run has begun: a first write racing it may come twice
                if new:
                    await client.subscribe(sorted(new))
                try:
                    await client.receive(TIMEOUT_S)
                except asyncio.TimeoutError:
                    raise AssertionError(f"nothing received for {TIMEOUT_S} s") from None
            return client
        finally:
            await client.close()

    return asyncio.run(watch())


def _check_stream(client: FoxgloveClient, loaded: Any, log_path: Path) -> None:
    """The latched topics once, the sampled ones at their rate in simulated time, and every
    topic as the log file holds it between its first and last message received."""
    for topic in LATCHED:
        seen = (topic in client.channels, topic in client.subscribed, client.statuses)
        assert len(client.received(topic)) == 1, (topic, "advertised, subscribed:", seen)
    for topic, period in _periods_ns(loaded).items():
        times = [f.log_time_ns for f in client.received(topic)]
        assert len(times) > 10, topic
        gaps = [b - a for a, b in itertools.pairwise(times)]
        assert all(0.5 * period < g < 1.5 * period for g in gaps), (topic, min(gaps), max(gaps))
        expected = (times[-1] - times[0]) / period + 1  # the simulated time received
        assert abs(len(times) - expected) < 1, (topic, len(times), expected)
    with log_path.open("rb") as f:
        logged: dict[str, list[tuple[int, bytes]]] = {}
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            logged.setdefault(channel.topic, []).append((message.log_time, message.data))
    assert client.subscribed == set(logged), "every topic of the log was advertised"
    for topic in LATCHED:
        assert [(f.log_time_ns, f.data) for f in client.received(topic)] == logged[topic]
    for topic in sorted(set(logged) - set(LATCHED)):
        got = [(f.log_time_ns, f.data) for f in client.received(topic)]
        if not got:  # the topic's messages all came before the client subscribed to it
            continue
        first, last = got[0][0], got[-1][0]
        window = [(ns, data) for ns, data in logged[topic] if first <= ns <= last]
        assert got == window, (topic, len(got), len(window))


def test_live_run_streams_every_channel(tmp_path: Path) -> None:
    from orchestrator.schema.loader import load_task_file
    from orchestrator.session import run_task

    if "live_port" not in inspect.signature(run_task).parameters:
        pytest.skip("live_port not wired yet")
    loaded = load_task_file(TASK)
    port = _free_port()
    log_path = tmp_path / "run.mcap"
    outcome: dict[str, Any] = {}

    def run() -> None:
        try:
            outcome["result"], _ = run_task(
                loaded, log_path=log_path, realtime=True, live_port=port
            )
        except BaseException as err:
            outcome["error"] = err

    # a run on a thread of its own writes its log in-process: the server is in this one
    thread = threading.Thread(target=run, name="live-run", daemon=True)
    thread.start()
    try:
        client = _watch(port, thread.is_alive)
    except OSError as err:
        thread.join(TIMEOUT_S)
        raise AssertionError(f"cannot connect: {err}; the run: {outcome}") from err
    finally:
        thread.join(TIMEOUT_S)
    assert not thread.is_alive(), "the run did not end"
    assert "error" not in outcome, outcome.get("error")
    assert outcome["result"].success, outcome["result"].reason
    _check_stream(client, loaded, log_path)


def test_run_task_live_serves_the_run_from_its_writer_process(tmp_path: Path) -> None:
    from orchestrator.schema.loader import load_task_file

    port = _free_port()
    log_path = tmp_path / "run.mcap"
    command = [*cli("run_task"), str(TASK), "--live", str(port), "--log", str(log_path)]
    with (tmp_path / "err.txt").open("w+") as err:
        proc = subprocess.Popen(command, env=cli_env(), stdout=subprocess.DEVNULL, stderr=err)
        try:
            try:
                client = _watch(port, lambda: proc.poll() is None)
            except OSError as error:
                proc.wait(TIMEOUT_S)
                err.seek(0)
                raise AssertionError(f"cannot connect: {error}; run-task: {err.read()}") from error
            assert proc.wait(TIMEOUT_S) == 0
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(TIMEOUT_S)
        err.seek(0)
        stderr = err.read()
    assert f"live view: ws://127.0.0.1:{port} (open it in Foxglove: Open connection" in stderr
    assert "writing the log in-process" not in stderr  # the forked writer served it
    _check_stream(client, load_task_file(TASK), log_path)


def test_run_task_live_on_a_taken_port_exits_2_saying_what_to_do(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from orchestrator.cli.run_task import main

    with LiveSink(0) as taken:
        code = main([str(TASK), "--live", str(taken.port), "--log", str(tmp_path / "x.mcap")])
    assert code == 2
    err = capsys.readouterr().err
    assert f"run-task: live view: 127.0.0.1:{taken.port} is already in use" in err
    assert not (tmp_path / "x.mcap").exists()  # refused before the run


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--live", "--no-log"], "--live serves the log's messages: drop --no-log"),
        (["--live", "http"], "argument --live: expected a port in 1..65535, got 'http'"),
        (["--live", "0"], "argument --live: expected a port in 1..65535, got '0'"),
    ],
)
def test_run_task_live_refuses_what_it_cannot_serve(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from orchestrator.cli.run_task import main

    try:
        code = main([str(TASK), *args])
    except SystemExit as exit:  # argparse's errors
        code = int(exit.code or 0)
    assert code == 2
    assert message in capsys.readouterr().err
