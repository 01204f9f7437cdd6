"""foxglove-sdk's log under a flood of bad client messages: at most a few lines a period, none
under ``vegplan run -q``, and the flood does not hold up the server."""

import asyncio
import logging
import time

import pytest

websockets = pytest.importorskip("websockets")
pytest.importorskip("foxglove")


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.records = []

    def emit(self, record):
        self.records.append(record)


async def _flood(port: int, n: int) -> float:
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.websocket.v1"], open_timeout=5,
                                  close_timeout=2) as ws:
        await asyncio.wait_for(ws.recv(), 5)
        t0 = time.perf_counter()
        for i in range(n):
            await ws.send("not json" if i % 2 else b"\x99 no such opcode")
        await asyncio.sleep(0.3)
        return time.perf_counter() - t0


@pytest.fixture
def collected():
    from vegplan.bridges.live import FOXGLOVE_LOGGER

    h = _Collect()
    root = logging.getLogger()
    root.addHandler(h)
    logger = logging.getLogger(FOXGLOVE_LOGGER)
    level = logger.level
    try:
        yield h
    finally:
        root.removeHandler(h)
        logger.setLevel(level)


def test_a_flood_of_bad_messages_gives_a_few_lines_not_one_each(collected):
    from vegplan.bridges.live import LiveView, route_foxglove_logging

    route_foxglove_logging(quiet=False)
    logging.getLogger("foxglove").setLevel(logging.NOTSET)
    with LiveView(0) as lv:
        asyncio.run(_flood(lv.port, 1000))
    fox = [r for r in collected.records if r.name.startswith("foxglove")]
    assert 1 <= len(fox) <= 6, [r.getMessage() for r in fox]
    assert all("Invalid message" in r.getMessage() for r in fox)


def test_quiet_silences_foxglove_sdk(collected):
    from vegplan.bridges.live import LiveView, route_foxglove_logging

    route_foxglove_logging(quiet=True)
    with LiveView(0) as lv:
        asyncio.run(_flood(lv.port, 200))
    assert [r for r in collected.records if r.name.startswith("foxglove")] == []


def test_the_rate_limit_says_how_many_it_dropped():
    from vegplan.bridges.live import _RateLimited

    h = _RateLimited(burst=2, period_s=0.05)
    got = _Collect()
    root = logging.getLogger()
    root.addHandler(got)
    try:
        for i in range(7):
            h.handle(logging.LogRecord("foxglove.x", logging.ERROR, __file__, 1, "bad %d", (i,), None))
        time.sleep(0.06)
        h.handle(logging.LogRecord("foxglove.x", logging.ERROR, __file__, 1, "bad %d", (7,), None))
    finally:
        root.removeHandler(got)
    msgs = [r.getMessage() for r in got.records]
    assert msgs[:2] == ["bad 0", "bad 1"] and len(msgs) == 3
    assert msgs[2].startswith("bad 7 (and 5 more foxglove-sdk messages, dropped")


def test_a_client_is_read_at_a_bounded_rate_beyond_its_burst():
    from vegplan.bridges import live

    async def takes(n):
        b = live._Bucket()
        t0 = time.monotonic()
        for _ in range(n):
            await b.take()
        return time.monotonic() - t0

    burst = asyncio.run(takes(live.UPSTREAM_BURST))
    beyond = asyncio.run(takes(live.UPSTREAM_BURST + 40))
    assert burst < 0.1  # a viewer's few messages pass at once
    assert beyond >= 40 / live.UPSTREAM_RATE * 0.9  # a flood waits in the client's socket
