"""A Foxglove client flooding the live view with bad messages (another process, as fast as it can
send): a kinematic ``field`` mission's wall time against the same mission with no client, median
of N alternated runs in one process, and how many lines foxglove-sdk's log wrote meanwhile.

    python benchmarks/bench_live_flood.py [N] [-q]

``-q`` silences foxglove-sdk's log as ``vegplan run -q`` does.
"""

from __future__ import annotations

import io
import logging
import statistics
import subprocess
import sys
import time

import _results  # benchmarks/_results.py: writes this run's figures into docs/results.md

FLOODER = """
import asyncio, sys, websockets
async def go():
    async with websockets.connect(f"ws://127.0.0.1:{sys.argv[1]}", subprotocols=["foxglove.websocket.v1"]) as ws:
        await ws.recv()
        print("ready", flush=True)
        while True:
            for _ in range(100):
                await ws.send("not json")
            await asyncio.sleep(0)
try:
    asyncio.run(go())
except Exception:
    pass
"""


def mission(flood: bool) -> float:
    from vegplan.bridges.live import LiveView
    from vegplan.mission import MissionConfig, iter_mission
    from vegplan.scenario import load_scenario

    sc = load_scenario("field")
    lv = LiveView(0, scenario=sc)
    proc = None
    try:
        if flood:
            proc = subprocess.Popen([sys.executable, "-c", FLOODER, str(lv.port)], stdout=subprocess.PIPE)
            assert proc.stdout is not None
            proc.stdout.readline()
            time.sleep(0.3)
        t0 = time.perf_counter()
        for _ in lv.publish(iter_mission(MissionConfig(sc, simulator="kinematic", progress_every_s=0.05))):
            pass
        return time.perf_counter() - t0
    finally:
        if proc is not None:
            proc.kill()
            proc.wait()
        lv.close()


def main() -> None:
    args = [a for a in sys.argv[1:] if a != "-q"]
    n = int(args[0]) if args else 5
    log = io.StringIO()
    logging.basicConfig(level=logging.WARNING, stream=log, format="%(levelname)s %(name)s: %(message)s")
    try:
        from vegplan.bridges.live import route_foxglove_logging
    except ImportError:  # a vegplan before the rate limit (for a before/after)
        if "-q" in sys.argv:
            logging.getLogger("foxglove").setLevel(logging.CRITICAL)
    else:
        route_foxglove_logging(quiet="-q" in sys.argv)
    mission(False)  # warm-up: compilation, the scenario's caches
    quiet, flooded = [], []
    for _ in range(n):
        quiet.append(mission(False))
        flooded.append(mission(True))
    q, f = statistics.median(quiet), statistics.median(flooded)
    print(f"field, kinematic, {n} runs each: no client {q:.3f} s, flooded {f:.3f} s (median), ratio {f / q:.2f}; "
          f"foxglove-sdk log lines written: {log.getvalue().count(chr(10))}")


if __name__ == "__main__":
    with _results.recorded("bench_live_flood"):
        main()
