"""Load on avmap.serve: N clients on loopback, each streaming a recording in real time (20 ms messages on a fixed
clock, the recording looped) for a bounded time; per N, the frames per second each client was sent back, and the
latency of every answer (audio message sent → its frames received), as percentiles.

A client holds real time when it gets frames at the model's rate (within 2 %) and its 99th-percentile latency stays
under one message period's worth of slack (100 ms): the server keeps up instead of queueing.

Usage: serve_load.py URL WAV [--clients 1,4,8,12,16] [--seconds 10] [--model NAME] [--lag 6] [--json OUT]
(the server: python3 -m avmap.serve --model M.npz --port P; results/serve/run.sh runs both).
"""
import argparse
import asyncio
import json
import time
import wave

import aiohttp
import numpy as np

PERIOD = 0.020  # s of audio per message


async def client(url, model, lag, pcm, rate, seconds, start_at):
    chunk = int(round(rate * PERIOD))
    latencies, receipts, sent = [], [], {}
    async with aiohttp.ClientSession() as s:
        async with s.ws_connect(url + "ws", max_msg_size=1 << 22) as ws:
            assert (await ws.receive_json())["type"] == "hello"
            await ws.send_json({"type": "start", "model": model, "lag": lag, "rate": rate})
            started = await ws.receive_json()
            assert started["type"] == "started", started

            async def reader():
                async for m in ws:
                    d = json.loads(m.data)
                    if d["type"] == "frames":
                        now = time.perf_counter()
                        receipts.append((now, len(d["articulators"])))
                        if d["seq"] in sent:  # not the end's
                            latencies.append(now - sent.pop(d["seq"]))
                    elif d["type"] == "done":
                        return

            task = asyncio.create_task(reader())
            n = int(seconds / PERIOD)
            while time.perf_counter() < start_at:
                await asyncio.sleep(0.001)
            t0 = time.perf_counter()
            for k in range(n):
                at = (k * chunk) % max(1, len(pcm) - chunk)
                delay = t0 + k * PERIOD - time.perf_counter()
                if delay > 0:
                    await asyncio.sleep(delay)
                sent[k + 1] = time.perf_counter()
                await ws.send_bytes(pcm[at:at + chunk].tobytes())
            t1 = time.perf_counter()
            # What arrived while the audio played: the frames of the last answer come a latency later.
            while sent and time.perf_counter() - t1 < 5:
                await asyncio.sleep(0.005)
            await ws.send_json({"type": "end"})
            await asyncio.wait_for(task, 30)
    # The steady rate: frames received from 1 s in to the last message's answer.
    steady = [k for t, k in receipts if t0 + 1.0 <= t <= t1]
    rate_held = sum(steady) / (t1 - t0 - 1.0)
    return {"frames_per_second": rate_held, "audio_seconds": n * PERIOD, "latencies": latencies,
            "frame_rate": started["frame_rate"], "algorithmic_latency_ms": started["latency_ms"]}


async def run(url, model, lag, pcm, rate, seconds, n):
    start_at = time.perf_counter() + 1.0
    results = await asyncio.gather(*[client(url, model, lag, pcm, rate, seconds, start_at + 0.003 * i) for i in range(n)])
    lat = np.concatenate([r["latencies"] for r in results]) * 1000
    fps = [r["frames_per_second"] for r in results]
    model_rate = results[0]["frame_rate"]
    held = sum(1 for r, f in zip(results, fps) if abs(f - model_rate) <= 0.02 * model_rate
               and np.percentile(r["latencies"], 99) * 1000 < 100)
    return {"clients": n, "held_real_time": held, "frames_per_second_min": min(fps), "frames_per_second_median": float(np.median(fps)),
            "model_rate": model_rate, "latency_ms": {p: float(np.percentile(lat, q)) for p, q in
                                                     (("p50", 50), ("p90", 90), ("p99", 99), ("max", 100))},
            "algorithmic_latency_ms": results[0]["algorithmic_latency_ms"], "answers": int(lat.size)}


def cpu_seconds(pid):
    """User + system CPU time of a process (Linux /proc), 0 without one."""
    if not pid:
        return 0.0
    import os
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("url")
    ap.add_argument("wav")
    ap.add_argument("--clients", default="1,4,8,12,16")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--model", default=None)
    ap.add_argument("--lag", type=int, default=6)
    ap.add_argument("--json", default=None)
    ap.add_argument("--server-pid", type=int, default=None, help="the server's process: its CPU time per run is reported")
    a = ap.parse_args()
    url = a.url if a.url.endswith("/") else a.url + "/"
    with wave.open(a.wav) as w:
        rate = w.getframerate()
        pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2")
        if w.getnchannels() > 1:
            pcm = pcm.reshape(-1, w.getnchannels())[:, 0].copy()

    async def model_name():
        async with aiohttp.ClientSession() as s:
            async with s.get(url + "api/models") as r:
                return (await r.json())["models"][0]["name"]

    model = a.model or asyncio.run(model_name())
    rows = []
    for n in [int(x) for x in a.clients.split(",")]:
        cpu0, wall0, own0 = cpu_seconds(a.server_pid), time.perf_counter(), time.process_time()
        r = asyncio.run(run(url, model, a.lag, pcm, rate, a.seconds, n))
        wall = time.perf_counter() - wall0
        r["load_cores_busy"] = (time.process_time() - own0) / wall  # this process: the clients
        if a.server_pid:
            r["server_cores_busy"] = (cpu_seconds(a.server_pid) - cpu0) / wall
        rows.append(r)
        L = r["latency_ms"]
        print(f"{n:3d} clients: {r['held_real_time']:3d} held real time; frames/s min {r['frames_per_second_min']:.1f} "
              f"(model {r['model_rate']:g}); answer latency p50 {L['p50']:.1f} p90 {L['p90']:.1f} p99 {L['p99']:.1f} "
              f"max {L['max']:.1f} ms (+ {r['algorithmic_latency_ms']:.0f} ms algorithmic)"
              + (f"; server {r['server_cores_busy']:.2f} cores busy" if a.server_pid else "")
              + f", clients {r['load_cores_busy']:.2f}", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"wav": a.wav, "seconds": a.seconds, "lag": a.lag, "model": model, "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
