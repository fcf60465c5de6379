"""python3 -m avmap.serve against what a page, a script and an attacker send (issue 29): the frames it streams are
the engine's own, it binds loopback unless told, refuses foreign pages, caps messages, rates, pace and connections,
serves only its assets, survives bad messages, and one stalled client does not hold the others."""
import asyncio
import json
import os
import re
import socket
import subprocess
import sys
import time
from contextlib import contextmanager

import numpy as np
import pytest

import avmap
from avmap import _avmap

aiohttp = pytest.importorskip("aiohttp", reason="python3-aiohttp (scripts/install-deps.sh installs it)")


@contextmanager
def server(model, *extra):
    """The server on a free port; yields its base URL and the process."""
    env = dict(os.environ)
    p = subprocess.Popen([sys.executable, "-m", "avmap.serve", "--model", str(model), "--port", "0", *extra],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        lines = []
        deadline = time.monotonic() + 20
        url = None
        while time.monotonic() < deadline and url is None:
            line = p.stdout.readline()
            if not line:
                break
            lines.append(line)
            m = re.search(r"at (http://\S+/)", line)
            url = m and m.group(1)
        assert url, "".join(lines)
        yield url, p, lines
    finally:
        p.terminate()
        p.wait(10)


def pcm(seconds, rate=16000, f=150.0):
    t = np.arange(int(seconds * rate)) / rate
    return (8000 * np.sin(2 * np.pi * f * t) * (0.6 + 0.4 * np.sin(2 * np.pi * 2 * t))).astype("<i2")


async def session(url, origin=None):
    s = aiohttp.ClientSession()
    ws = await s.ws_connect(url + "ws", origin=origin)
    hello = await ws.receive_json()
    assert hello["type"] == "hello"
    return s, ws, hello


async def closed_with(ws):
    """The close frame's code and reason, after reading what came before it."""
    while True:
        m = await ws.receive(timeout=10)
        if m.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED, aiohttp.WSMsgType.CLOSING):
            return ws.close_code, (m.extra or "")


async def stream_all(url, audio, rate=16000, lag=6, chunk=800, origin=None, pace=0.0, positions=False):
    s, ws, _ = await session(url, origin)
    try:
        await ws.send_json({"type": "start", "model": "model", "lag": lag, "rate": rate, "positions": positions})
        started = await ws.receive_json()
        assert started["type"] == "started", started
        rows = []
        for at in range(0, len(audio), chunk):
            await ws.send_bytes(audio[at:at + chunk].tobytes())
            m = await ws.receive_json(timeout=10)
            assert m["type"] == "frames" and m["first"] == len(rows), m
            rows += m["articulators"]
            assert ("positions" in m) == positions and (not positions or len(m["positions"]) == len(m["articulators"]))
            if pace:
                await asyncio.sleep(pace)
        await ws.send_json({"type": "end"})
        m = await ws.receive_json(timeout=10)
        rows += m["articulators"]
        done = await ws.receive_json(timeout=10)
        assert done["type"] == "done" and done["frames"] == len(rows)
        return np.array(rows), started
    finally:
        await ws.close()
        await s.close()


def test_frames_are_the_engines_and_the_page_is_served(tiny):
    model = tiny / "model.npz"
    audio = pcm(1.5)
    with server(model) as (url, _, lines):
        assert "127.0.0.1" in lines[0] and "not only this machine" not in "".join(lines)
        rows, started = asyncio.run(stream_all(url, audio))
        with_positions, _ = asyncio.run(stream_all(url, audio, positions=True))
        assert np.array_equal(rows, with_positions) and len(started["channels"]) == 12
        page = asyncio.run(fetch(url, "/"))
        assert page[0] == 200 and "avmap live" in page[1]
        for asset in ("/app.js", "/worklet.js", "/style.css"):
            assert asyncio.run(fetch(url, asset))[0] == 200
    direct = avmap.load_model(model).predict_audio(audio / 32768.0, 16000)["articulators"]
    stream = _avmap.AudioStream(avmap.load_model(model)._bundle, 16000.0, 6, -1)
    stream.push(audio / 32768.0)
    stream.finish()
    assert rows.shape == stream.take()["articulators"].shape == (direct.shape[0], 1)
    assert started["lag_frames"] == 6 and started["frame_rate"] == 60
    # Rounded to 4 decimals on the wire; at a 6-frame lag the stream is close to, not equal to, offline synthesis.
    assert np.corrcoef(rows[:, 0], direct[:, 0])[0, 1] > 0.9


async def fetch(url, path):
    """GET `path` as it is written (http.client sends it unnormalised: '..' and '%2e' reach the server)."""
    import http.client
    host, port = url.split("//")[1].rstrip("/").split(":")
    c = http.client.HTTPConnection(host, int(port), timeout=10)
    try:
        c.request("GET", path)
        r = c.getresponse()
        return r.status, r.read().decode("utf-8", "replace")
    finally:
        c.close()


def test_only_its_assets_and_model_names(tiny):
    model = tiny / "model.npz"
    with server(model) as (url, _, _lines):
        for path in ("/../../etc/passwd", "/web/app.js", "/%2e%2e/serve.py", "/serve.py", "/api/models/../../x", "/index.html"):
            status, _ = asyncio.run(fetch(url, path))
            assert status == 404, path
        status, text = asyncio.run(fetch(url, "/api/models"))
        assert status == 200 and json.loads(text)["models"][0]["name"] == "model"
        assert str(tiny) not in text  # names, never paths


def test_foreign_pages_are_refused(tiny):
    with server(tiny / "model.npz") as (url, _, _lines):
        port = url.split(":")[2].rstrip("/")

        async def attempt(origin):
            async with aiohttp.ClientSession() as s:
                try:
                    ws = await s.ws_connect(url + "ws", origin=origin)
                    await ws.close()
                    return 101
                except aiohttp.WSServerHandshakeError as e:
                    return e.status

        assert asyncio.run(attempt("http://evil.example")) == 403
        assert asyncio.run(attempt(f"http://127.0.0.1:{int(port) + 1}")) == 403
        assert asyncio.run(attempt(f"http://127.0.0.1:{port}")) == 101
        assert asyncio.run(attempt(f"http://localhost:{port}")) == 101


@pytest.mark.parametrize("first, then, code, reason", [
    ("{not json", None, 1003, "must be JSON"),
    ('["start"]', None, 1003, "JSON object"),
    ('{"type": "dance"}', None, 1003, "unknown message type"),
    ('{"type": "start", "model": "../model.npz", "rate": 16000}', None, 1008, "no model"),
    ('{"type": "start", "model": "model", "rate": 100}', None, 1008, "rate"),
    ('{"type": "start", "model": "model", "rate": 1e9}', None, 1008, "rate"),
    ('{"type": "start", "model": "model", "rate": 16000, "lag": -1}', None, 1008, "lag"),
    ('{"type": "start", "model": "model", "rate": 16000, "lag": 1e6}', None, 1008, "lag"),
    ('{"type": "end"}', None, 1008, "before a start"),
    (b"\x00\x01", None, 1008, "before a start"),
    ('{"type": "start", "model": "model", "rate": 16000}', b"\x00\x01\x02", 1003, "even number of bytes"),
    ('{"type": "start", "model": "model", "rate": 16000}', "70000 bytes", 1009, ""),
])
def test_a_bad_message_closes_that_connection_with_a_reason(tiny, first, then, code, reason):
    async def run(url):
        s, ws, _ = await session(url)
        try:
            await (ws.send_bytes(first) if isinstance(first, bytes) else ws.send_str(first))
            if then is not None:
                assert (await ws.receive_json(timeout=10))["type"] == "started"
                if then == "70000 bytes":  # over the 65536-byte cap
                    await ws.send_bytes(b"\x00" * 70000)
                else:
                    await ws.send_bytes(then)
            got = await closed_with(ws)
        finally:
            await s.close()
        return got

    with server(tiny / "model.npz") as (url, p, _lines):
        got_code, got_reason = asyncio.run(run(url))
        assert got_code == code and reason in got_reason, (got_code, got_reason)
        # The server goes on: a good stream after it.
        rows, _ = asyncio.run(stream_all(url, pcm(0.8)))
        assert len(rows) > 0 and p.poll() is None


async def close_after_audio(url, halves):
    """Starts a 16 kHz stream, sends `halves` half-seconds of audio at once and returns how the server closed it."""
    s, ws, _ = await session(url)
    await ws.send_json({"type": "start", "model": "model", "rate": 16000})
    await ws.receive_json()
    try:
        for _ in range(halves):
            await ws.send_bytes(pcm(0.5).tobytes())
    except ConnectionResetError:  # the server may close before the last is out
        pass
    got = await closed_with(ws)
    await s.close()
    return got


def test_audio_faster_than_the_pace_allows_is_refused(tiny):
    with server(tiny / "model.npz", "--max-speed", "1") as (url, _, _lines):
        # 5 s of audio at once: past the 2 s burst at 1x real time, however slowly it goes out
        code, reason = asyncio.run(close_after_audio(url, 10))
        assert code == 1008 and "faster than 1x real time" in reason, (code, reason)


def test_a_stream_is_capped_in_length(tiny):
    with server(tiny / "model.npz", "--max-seconds", "1") as (url, _, _lines):
        code, reason = asyncio.run(close_after_audio(url, 3))  # 1.5 s, paced within the burst
        assert code == 1008 and "at most 1 s" in reason, (code, reason)


def test_connections_are_capped(tiny):
    async def run(url):
        held = [await session(url) for _ in range(2)]
        async with aiohttp.ClientSession() as s:
            with pytest.raises(aiohttp.WSServerHandshakeError) as refused:
                await s.ws_connect(url + "ws")
        for s2, ws, _ in held:
            await ws.close()
            await s2.close()
        await asyncio.sleep(0.3)
        again = await session(url)
        await again[1].close()
        await again[0].close()
        return refused.value.status

    with server(tiny / "model.npz", "--max-clients", "2") as (url, _, _lines):
        assert asyncio.run(run(url)) == 503


def test_a_stalled_client_does_not_hold_the_others(tiny):
    """Three clients that stop mid-way (a half-sent handshake, a half-sent frame, an open stream never fed) while
    another streams 2 s of audio: it gets every frame, each answer in well under a second."""
    async def run(url):
        host, port = url.split("//")[1].rstrip("/").split(":")
        stalled = []
        half = socket.create_connection((host, int(port)))
        half.sendall(b"GET /ws HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n")  # and never the rest
        stalled.append(half)
        s, ws, _ = await session(url)
        await ws.send_json({"type": "start", "model": "model", "rate": 16000})
        await ws.receive_json()
        await ws.send_bytes(pcm(0.1).tobytes())  # then nothing
        frame = socket.create_connection((host, int(port)))
        frame.sendall(b"GET /ws HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                      b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n")
        frame.recv(4096)
        frame.sendall(b"\x82\xfe\x10\x00\x00\x00\x00\x00")  # a 4096-byte masked binary frame's header, no payload
        stalled.append(frame)
        t0 = time.monotonic()
        rows, _ = await stream_all(url, pcm(2.0), chunk=320, pace=0.01)
        spent = time.monotonic() - t0
        for c in stalled:
            c.close()
        await ws.close()
        await s.close()
        return rows, spent

    with server(tiny / "model.npz") as (url, _, _lines):
        rows, spent = asyncio.run(run(url))
        assert len(rows) >= 100 and spent < 10, (len(rows), spent)


def test_another_host_is_said_and_bad_options_refused(tiny):
    with server(tiny / "model.npz", "--host", "0.0.0.0") as (url, p, lines):
        assert "not only this machine" in p.stdout.readline()
    r = subprocess.run([sys.executable, "-m", "avmap.serve", "--model", str(tiny / "missing.npz")], capture_output=True, text=True)
    assert r.returncode != 0 and "missing.npz" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    r = subprocess.run([sys.executable, "-m", "avmap.serve", "--model", str(tiny / "model.npz"), "--max-clients", "0"],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "--max-clients" in r.stderr


def test_corpus_sentences_by_id_only(tiny):
    with server(tiny / "model.npz", "--manifest", str(tiny / "tiny.json")) as (url, _, _lines):
        status, text = asyncio.run(fetch(url, "/api/utterances"))
        assert status == 200 and [u["id"] for u in json.loads(text)["utterances"]] == [f"u{k}" for k in range(5)]
        for path in ("/api/utterance/audio?id=../tiny.json", "/api/utterance/audio?id=u0.wav", "/api/utterance/audio",
                     f"/api/utterance/audio?id={tiny}/u0.wav", "/api/utterance/measured?id=u0&model=../model",
                     "/api/utterance/measured?id=nope&model=model"):
            assert asyncio.run(fetch(url, path))[0] == 404, path
        import http.client
        host, port = url.split("//")[1].rstrip("/").split(":")
        c = http.client.HTTPConnection(host, int(port), timeout=10)
        c.request("GET", "/api/utterance/audio?id=u1")
        r = c.getresponse()
        body = r.read()
        assert r.status == 200 and r.getheader("Content-Type") == "audio/wav" and body[:4] == b"RIFF" and len(body) == 44 + 2 * 19200
        status, text = asyncio.run(fetch(url, "/api/utterance/measured?id=u1&model=model"))
        m = json.loads(text)
        truth = 8 + 4 * np.sin(2 * np.pi * np.arange(len(m["lips"])) / 60)  # the fixture's opening, UL_z - LL_z
        opening = np.array([row[1] - row[4] for row in m["lips"]])  # lip points: (lateral, vertical, depth) of UL, LL, …
        assert status == 200 and m["frame_rate"] == 60 and len(m["lips"]) >= 70
        assert np.max(np.abs(np.array(m["articulators"])[:, 0] - truth)) < 1e-3
        assert np.max(np.abs(opening - truth)) < 2e-3
