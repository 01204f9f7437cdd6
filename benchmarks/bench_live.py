"""Cost of ``--live``: a kinematic ``field`` mission published by ``LiveView`` to a Foxglove
WebSocket client (``websockets``, in another process) subscribed to every channel, against the
same mission without; median of N alternated runs in one process.

    python benchmarks/bench_live.py [N] [kinematic|pybullet]
"""
import asyncio, json, statistics, sys, threading, time
import websockets
import _results  # benchmarks/_results.py: writes this run's figures into docs/results.md
from vegplan.bridges.live import LiveView
from vegplan.mission import MissionConfig, iter_mission
from vegplan.scenario import load_scenario

N = int(sys.argv[1]) if len(sys.argv) > 1 else 7
SIM = sys.argv[2] if len(sys.argv) > 2 else "kinematic"
sc = load_scenario("field")
live = LiveView(0, scenario=sc, beliefs=sc.prior_beliefs())
stop = threading.Event(); received = [0]
async def client():
    async with websockets.connect(f"ws://127.0.0.1:{live.port}", subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        while not stop.is_set():
            try: m = await asyncio.wait_for(ws.recv(), 0.2)
            except asyncio.TimeoutError: continue
            if isinstance(m, str):
                d = json.loads(m)
                if d.get("op") == "advertise":
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": c["id"], "channelId": c["id"]} for c in d["channels"]]}))
            else: received[0] += 1
import subprocess
if "--client" in sys.argv:
    live.close(); port = int(sys.argv[sys.argv.index("--client") + 1]); sys.exit(0)
CLIENT = """
import asyncio, json, sys, websockets
async def main():
    n = 0
    async with websockets.connect(f"ws://127.0.0.1:{sys.argv[1]}", subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        try:
            while True:
                m = await ws.recv()
                if isinstance(m, str):
                    d = json.loads(m)
                    if d.get("op") == "advertise":
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": c["id"], "channelId": c["id"]} for c in d["channels"]]}))
                else:
                    n += 1
        except websockets.ConnectionClosed:
            pass
    print(n)
asyncio.run(main())
"""
proc = subprocess.Popen([sys.executable, "-c", CLIENT, str(live.port)], stdout=subprocess.PIPE, text=True)
time.sleep(1.0)
base_cfg = MissionConfig(sc, simulator=SIM)
live_cfg = MissionConfig(sc, simulator=SIM, progress_every_s=base_cfg.control_dt_s)
def once(cfg, with_live):
    t0 = time.perf_counter()
    evs = iter_mission(cfg)
    for _ in (live.publish(evs) if with_live else evs): pass
    return time.perf_counter() - t0
once(base_cfg, False); once(live_cfg, True); time.sleep(0.5)  # warm-up (JIT, client subscribed)
b, l = [], []
for _ in range(N):
    b.append(once(base_cfg, False)); l.append(once(live_cfg, True))
live.close(); received[0] = int(proc.communicate(timeout=10)[0].strip() or 0)
mb, ml = statistics.median(b), statistics.median(l)
line = (f"without --live: median {mb*1e3:.0f} ms; with --live (client subscribed to all): median {ml*1e3:.0f} ms; "
        f"ratio {ml/mb:.3f}; messages received {received[0]} ({received[0]/(N+1):.0f} per mission)")
print(line)
_results.write(f"bench_live-{SIM}", f"{SIM} field mission, median of {N}: {line}")
