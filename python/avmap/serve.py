"""Lips from your microphone in a browser: ``python3 -m avmap.serve --model M.npz``.

A local web server with one page and one WebSocket (aiohttp, Debian's
python3-aiohttp). The page captures the microphone (getUserMedia and an
AudioWorklet) or plays a dropped WAV, and sends 16-bit PCM as it comes; the
server runs avmap's streaming synthesiser (``avmap stream``'s, one per
connection) and answers every audio message with the frames it decided, their
articulators and the lip points ``avmap render`` draws.

Why Python and aiohttp: Debian 12 has no maintained C++ WebSocket server that
builds cleanly with its Asio (websocketpp 0.8 predates it; cpp-httplib 0.11
has no WebSockets); aiohttp serves HTTP and WebSockets from one well-kept
library, asyncio keeps one connection's slow socket from holding the others,
and the engine releases the GIL while it computes.

The protocol (one connection, any number of streams one after the other)::

    server → {"type": "hello", "models": [...], "limits": {...}}
    client → {"type": "start", "model": NAME, "lag": FRAMES, "rate": HZ, "positions": false}
    server → {"type": "started", "frame_rate": …, "latency_ms": …, "lag_frames": …, "channels": […], …}
    client → binary: int16 little-endian mono PCM      (any number)
    server → {"type": "frames", "seq": k, "first": f, "articulators": [[…]],
              "lips": [[15 numbers]], "compute_ms": …}  (one per binary message;
              with "positions": true in start, also "positions": [[mm per channel]])
    client → {"type": "end"}
    server → the last frames, then {"type": "done", "frames": …, "audio_seconds": …,
              "compute_seconds": …}

Safety: it binds 127.0.0.1 unless ``--host`` says otherwise (and then says
so); a WebSocket whose Origin is not the server's own page is refused (403);
messages are capped (``--max-message``), so are the sample rate, the audio's
pace (``--max-speed`` × real time after a burst of 2 s), a stream's length
(``--max-seconds``) and the connections (``--max-clients``: 503 beyond). The
page names models by the names listed in ``hello`` and assets by fixed routes:
no request names a file. A bad message closes that connection with a reason
(1003, 1008 or 1009); the server goes on.

With ``--stem-e2va DIR`` or ``--manifest FILE`` the page also lists the
corpus's sentences: it fetches one's recording (``/api/utterance/audio?id=``)
and plays it as a dropped file, with the measured lips beside the predicted
ones (``/api/utterance/measured?id=&model=``). Sentences are named by id.
"""
import argparse
import asyncio
import concurrent.futures
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from . import _avmap

__all__ = ["Server", "main"]

WEB = Path(__file__).resolve().parent / "web"
ASSETS = {  # route → (file in web/, content type)
    "/": ("index.html", "text/html; charset=utf-8"),
    "/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/worklet.js": ("worklet.js", "text/javascript; charset=utf-8"),
    "/style.css": ("style.css", "text/css; charset=utf-8"),
}
MIN_RATE, MAX_RATE = 8000, 192000
BURST_SECONDS = 2.0
SEND_TIMEOUT = 10.0  # s a client may take to accept one message before it is dropped


class ClientError(Exception):
    """A message that ends its connection: a WebSocket close code and the reason sent with it."""

    def __init__(self, code, reason):
        super().__init__(reason)
        self.code = code
        self.reason = reason[:120]  # a close frame's reason is at most 123 bytes


def _rows(a, digits=4):
    """A frames × k array as JSON lists, rounded, NaN as null."""
    out = np.round(np.asarray(a, dtype=np.float64), digits).tolist()
    return [[None if (v != v) else v for v in row] for row in out]


class Server:
    """The models served (name → bundle), the limits, and the aiohttp application."""

    def __init__(self, models, host="127.0.0.1", port=8765, max_clients=16, max_message=1 << 16, max_speed=32.0,
                 max_seconds=600.0, allow_origins=(), threads=None, corpus=None):
        from aiohttp import web  # imported here: the rest of the package does not need aiohttp

        self.web = web
        self.models = models
        self.host, self.port = host, port
        self.max_clients, self.max_message, self.max_speed, self.max_seconds = max_clients, max_message, max_speed, max_seconds
        self.allow_origins = set(allow_origins)
        self.clients = 0
        self.pool = concurrent.futures.ThreadPoolExecutor(max_workers=threads or os.cpu_count() or 2)
        self.app = web.Application(client_max_size=1 << 16)
        for route in ASSETS:
            self.app.router.add_get(route, self.asset)
        self.app.router.add_get("/ws", self.socket)
        self.app.router.add_get("/api/models", self.list_models)
        self.app.router.add_get("/api/utterances", self.list_utterances)
        self.app.router.add_get("/api/utterance/audio", self.utterance_audio)
        self.app.router.add_get("/api/utterance/measured", self.utterance_measured)
        # A corpus (manifest or STEM-E2VA folder): its sentences by id, their audio and measured lips.
        self.corpus = corpus  # {"manifest"|"stem_e2va": path} or None
        self.utterances = {}
        if corpus:
            _, self.corpus_channels, listed = _avmap.corpus_utterances(corpus.get("manifest", ""), corpus.get("stem_e2va", ""))
            self.utterances = {u["id"]: u for u in listed}
        self.described = {}
        for name, bundle in models.items():
            stream = _avmap.AudioStream(bundle, 16000.0, 6, -1)
            d = stream.describe()
            self.described[name] = {"name": name, "method": d["method"], "frame_rate": d["frame_rate"],
                                    "articulators": d["articulators"], "measured_corners": d["measured_corners"],
                                    "measured_width": d["measured_width"], "has_jaw": d["has_jaw"]}

    # The page's own origins: where it is served from.
    def origins(self):
        hosts = {self.host}
        if self.host in ("127.0.0.1", "localhost", "::1"):
            hosts |= {"127.0.0.1", "localhost", "[::1]"}
        return {f"http://{h}:{self.port}" for h in hosts} | self.allow_origins

    def limits(self):
        return {"max_message_bytes": self.max_message, "min_rate": MIN_RATE, "max_rate": MAX_RATE,
                "max_speed": self.max_speed, "burst_seconds": BURST_SECONDS, "max_seconds": self.max_seconds,
                "max_clients": self.max_clients}

    async def asset(self, request):
        name, kind = ASSETS[request.path]
        return self.web.Response(body=(WEB / name).read_bytes(), content_type=kind.split(";")[0], charset="utf-8",
                                 headers={"Cache-Control": "no-store", "X-Content-Type-Options": "nosniff"})

    async def list_models(self, request):
        return self.web.json_response({"models": list(self.described.values()), "limits": self.limits()})

    async def list_utterances(self, request):
        return self.web.json_response({"utterances": list(self.utterances.values())})

    def utterance(self, request):
        """The corpus utterance a request names by id (404 for any other)."""
        u = self.utterances.get(request.query.get("id", ""))
        if u is None:
            raise self.web.HTTPNotFound(text="no such utterance in the served corpus\n")
        return u["id"]

    def read(self, uid, **options):
        from . import corpus
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            got = corpus.read(utterances=[uid], strict=True, **self.corpus, **options)
        return got[0]

    async def utterance_audio(self, request):
        """An utterance's recording as a 16-bit WAV (the page plays it and streams it as a dropped file)."""
        uid = self.utterance(request)

        def wav():
            import io
            import wave
            u = self.read(uid)
            pcm = np.clip(np.round(np.asarray(u["audio"]) * 32768.0), -32768, 32767).astype("<i2")
            b = io.BytesIO()
            with wave.open(b, "wb") as w:
                w.setnchannels(1)
                w.setsampwidth(2)
                w.setframerate(int(round(u["sample_rate"])))
                w.writeframes(pcm.tobytes())
            return b.getvalue()

        try:
            body = await self.compute(wav)
        except ValueError as e:
            raise self.web.HTTPUnprocessableEntity(text=f"{uid}: {e}\n") from None
        return self.web.Response(body=body, content_type="audio/wav")

    async def utterance_measured(self, request):
        """An utterance's measured lips at a model's frame rate: the lip points and articulators of its visual vectors."""
        uid = self.utterance(request)
        name = request.query.get("model", "")
        if name not in self.models:
            raise self.web.HTTPNotFound(text="no such model\n")
        model = self.models[name]
        if list(model.channels) != list(self.corpus_channels):
            raise self.web.HTTPUnprocessableEntity(text=f"the corpus's visual channels are not model {name}'s\n")

        def measured():
            u = self.read(uid, features="pp", context=False, front_end=json.loads(model.front_end))
            return {"id": uid, "frame_rate": u["frame_rate"], "articulators": _rows(u["articulators"]),
                    "lips": _rows(_avmap.lip_points(model, u["visual"]), 3)}

        try:
            return self.web.json_response(await self.compute(measured))
        except ValueError as e:
            raise self.web.HTTPUnprocessableEntity(text=f"{uid}: {e}\n") from None

    async def socket(self, request):
        web = self.web
        origin = request.headers.get("Origin")
        # A browser always sends its page's Origin: another site's page must not drive this server. A client that is not
        # a browser sends none (the load test, a script) and is let in.
        if origin is not None and origin not in self.origins():
            return web.Response(status=403, text=f"origin {origin} is not this server's page\n")
        if self.clients >= self.max_clients:
            return web.Response(status=503, text=f"the server already has its {self.max_clients} connections\n")
        ws = web.WebSocketResponse(max_msg_size=self.max_message, heartbeat=20.0)
        await ws.prepare(request)
        self.clients += 1
        try:
            await Connection(self, ws).run()
        finally:
            self.clients -= 1
        return ws

    async def compute(self, f, *args):
        return await asyncio.get_running_loop().run_in_executor(self.pool, f, *args)

    def serve(self):
        """Listens (port 0: any free one), says where once it does, and serves until SIGINT or SIGTERM."""
        asyncio.run(self._serve())

    async def _serve(self):
        import signal
        runner = self.web.AppRunner(self.app, handle_signals=False)
        await runner.setup()
        site = self.web.TCPSite(runner, self.host, self.port)
        try:
            await site.start()
            self.port = site._server.sockets[0].getsockname()[1]  # the port bound (aiohttp 3.8 has no public accessor)
            loopback = self.host in ("127.0.0.1", "localhost", "::1")
            where = f"http://{'[::1]' if self.host == '::1' else self.host}:{self.port}/"
            print(f"serve: {len(self.models)} model{'s' if len(self.models) != 1 else ''} ({', '.join(self.models)}) at {where}",
                  flush=True)
            if not loopback:
                print(f"serve: listening on {self.host}, not only this machine: anyone who can reach it can use the models "
                      f"(pages from {', '.join(sorted(self.origins()))} only)", flush=True)
            stop = asyncio.Event()
            loop = asyncio.get_running_loop()
            for sig in (signal.SIGINT, signal.SIGTERM):
                loop.add_signal_handler(sig, stop.set)
            await stop.wait()
        finally:
            await runner.cleanup()
            self.pool.shutdown(wait=False, cancel_futures=True)


class Connection:
    """One WebSocket: its stream, and the checks on what the client sends."""

    def __init__(self, server, ws):
        self.server, self.ws = server, ws
        self.stream = None

    async def send(self, message):
        await asyncio.wait_for(self.ws.send_str(json.dumps(message, separators=(",", ":"))), SEND_TIMEOUT)

    async def run(self):
        from aiohttp import WSMsgType

        ws = self.ws
        try:
            await self.send({"type": "hello", "models": list(self.server.described.values()), "limits": self.server.limits()})
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    await self.on_text(msg.data)
                elif msg.type == WSMsgType.BINARY:
                    await self.on_audio(msg.data)
                elif msg.type == WSMsgType.ERROR:
                    break
            # aiohttp ends the loop itself on a message over the cap, closing with 1009.
        except ClientError as e:
            await ws.close(code=e.code, message=e.reason.encode())
        except (asyncio.TimeoutError, ConnectionError):
            await ws.close(code=1011, message=b"the client did not take its messages")

    async def on_text(self, data):
        try:
            m = json.loads(data)
        except ValueError:
            raise ClientError(1003, "a text message must be JSON") from None
        if not isinstance(m, dict) or not isinstance(m.get("type"), str):
            raise ClientError(1003, "a message must be a JSON object with a 'type'")
        if m["type"] == "start":
            await self.start(m)
        elif m["type"] == "end":
            await self.end()
        else:
            raise ClientError(1003, f"unknown message type {m['type'][:40]!r}")

    async def start(self, m):
        s = self.server
        name = m.get("model", next(iter(s.models)))
        if not isinstance(name, str) or name not in s.models:
            raise ClientError(1008, f"no model {str(name)[:40]!r}: the server has {', '.join(s.models)}"[:120])
        lag, rate = m.get("lag", 6), m.get("rate")
        if isinstance(lag, bool) or not isinstance(lag, int) or not 0 <= lag <= 600:
            raise ClientError(1008, "lag: frames, an integer from 0 to 600")
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not MIN_RATE <= rate <= MAX_RATE:
            raise ClientError(1008, f"rate: the sample rate in Hz, {MIN_RATE} to {MAX_RATE}")
        try:
            self.stream = await s.compute(_avmap.AudioStream, s.models[name], float(rate), lag, -1)
        except ValueError as e:
            raise ClientError(1008, f"start: {e}") from None
        positions = m.get("positions", False)
        if not isinstance(positions, bool):
            raise ClientError(1008, "positions: true or false")
        self.positions = positions
        self.rate, self.samples, self.seq, self.compute_seconds = float(rate), 0, 0, 0.0
        self.started = time.monotonic()
        d = self.stream.describe()
        d.update({"type": "started", "model": name, "rate": self.rate, "channels": list(s.models[name].channels)})
        await self.send(d)

    async def on_audio(self, data):
        if self.stream is None:
            raise ClientError(1008, "audio before a start message")
        if len(data) % 2:
            raise ClientError(1003, "audio must be 16-bit PCM: an even number of bytes")
        n = len(data) // 2
        self.samples += n
        seconds = self.samples / self.rate
        if seconds > self.server.max_seconds:
            raise ClientError(1008, f"a stream is at most {self.server.max_seconds:g} s of audio")
        allowed = self.server.max_speed * (time.monotonic() - self.started) + BURST_SECONDS
        if seconds > allowed:
            raise ClientError(1008, f"audio arrives faster than {self.server.max_speed:g}x real time")
        samples = np.frombuffer(data, dtype="<i2").astype(np.float64) / 32768.0
        frames = await self.step(lambda: self.stream.push(samples))
        await self.send(frames)

    async def step(self, f):
        def work():
            t0 = time.perf_counter()
            f()
            d = self.stream.take()
            return d, time.perf_counter() - t0

        try:
            d, spent = await self.server.compute(work)
        except ValueError as e:
            raise ClientError(1008, str(e)) from None
        self.compute_seconds += spent
        self.seq += 1
        out = {"type": "frames", "seq": self.seq, "first": int(d["first"]), "articulators": _rows(d["articulators"]),
               "lips": _rows(d["lips"], 3), "compute_ms": round(1000.0 * spent, 3)}
        if self.positions:
            out["positions"] = _rows(d["positions"], 3)
        return out

    async def end(self):
        if self.stream is None:
            raise ClientError(1008, "end before a start message")
        frames = await self.step(self.stream.finish)
        await self.send(frames)
        await self.send({"type": "done", "frames": int(self.stream.frames_taken), "audio_seconds": self.samples / self.rate,
                         "compute_seconds": self.compute_seconds})
        self.stream = None


def _model_names(paths):
    """Models by their file names (without .npz), made unique where two share one."""
    names = {}
    for p in paths:
        base = Path(p).name
        base = base[:-4] if base.endswith(".npz") else base
        name, k = base, 2
        while name in names:
            name, k = f"{base}-{k}", k + 1
        names[name] = p
    return names


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python3 -m avmap.serve", description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", action="append", required=True, help="a bundle of avmap train (repeat for several)")
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    parser.add_argument("--port", type=int, default=8765, help="port (default 8765; 0: any free one, printed)")
    parser.add_argument("--max-clients", type=int, default=16, help="connections at once (default 16)")
    parser.add_argument("--max-message", type=int, default=1 << 16, help="bytes in one message (default 65536)")
    parser.add_argument("--max-speed", type=float, default=32.0, help="audio at most this many times real time (default 32)")
    parser.add_argument("--max-seconds", type=float, default=600.0, help="seconds of audio in one stream (default 600)")
    parser.add_argument("--allow-origin", action="append", default=[], help="another page origin allowed (e.g. http://host:port)")
    parser.add_argument("--threads", type=int, default=0, help="threads computing the streams (default: one per core)")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--stem-e2va", help="a STEM-E2VA folder: its sentences on the page, with their measured lips")
    source.add_argument("--manifest", help="a corpus manifest (avmap corpus manifest), likewise")
    a = parser.parse_args(argv)
    if not 0 <= a.port <= 65535:
        parser.error(f"--port takes 0 to 65535, got {a.port}")
    for what, v, lo, hi in (("--max-clients", a.max_clients, 1, 10000), ("--max-message", a.max_message, 1024, 1 << 26),
                            ("--max-speed", a.max_speed, 1.0, 1e4), ("--max-seconds", a.max_seconds, 1.0, 86400.0),
                            ("--threads", a.threads, 0, 1024)):
        if not (lo <= v <= hi) or (isinstance(v, float) and math.isnan(v)):
            parser.error(f"{what} takes {lo:g} to {hi:g}, got {v}")
    try:
        import aiohttp  # noqa: F401
    except ImportError:
        sys.exit("serve: needs aiohttp (Debian: apt-get install python3-aiohttp; scripts/install-deps.sh installs it)")
    models = {}
    for name, path in _model_names(a.model).items():
        try:
            models[name] = _avmap.load_av_model(str(path))
            _avmap.AudioStream(models[name], 16000.0, 6, -1)  # a layout without lips fails here, naming the file
        except ValueError as e:
            sys.exit(f"serve: {path}: {e}" if str(path) not in str(e) else f"serve: {e}")
    corpus = {"stem_e2va": a.stem_e2va} if a.stem_e2va else {"manifest": a.manifest} if a.manifest else None
    try:
        server = Server(models, a.host, a.port, a.max_clients, a.max_message, a.max_speed, a.max_seconds, a.allow_origin,
                        a.threads or None, corpus)
    except ValueError as e:  # the corpus: a folder or manifest it cannot list
        sys.exit(f"serve: {e}")
    try:
        server.serve()
    except OSError as e:
        sys.exit(f"serve: cannot listen on {a.host}:{a.port}: {e.strerror or e}")


if __name__ == "__main__":
    main()
