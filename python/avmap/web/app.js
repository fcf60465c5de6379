// avmap live: the microphone (or a dropped WAV) to the server as 16-bit PCM,
// the lips it predicts drawn as `avmap render` draws them (front and profile
// views, scrolling articulator traces). window.avmap holds the frame log and
// the figures shown, for tests and for the console.
"use strict";

const $ = (id) => document.getElementById(id);
const PREDICTED = "rgb(236,64,52)", MEASURED = "rgb(70,205,100)", PANEL = "rgb(36,38,44)", BACKGROUND = "rgb(28,29,34)", GRID = "rgb(70,72,80)";
const NOMINAL = 10.0; // mm: the smallest range a view or trace spans (render's)
const TRACE_SECONDS = 3.0;

// What the page knows and shows; tests read it.
const log = {
  state: "connecting", models: [], limits: null, started: null, done: null, closed: null,
  lips: [],          // per frame: 15 numbers (upper, lower, left, right, jaw × lateral, vertical, depth; null: none)
  articulators: [],  // per frame: one value per articulator (mm)
  receipts: [],      // [performance.now() ms, frames in the message] per frames message
  measured: null,    // a corpus sentence's measured lips: { lips, articulators } per frame, as the predicted ones
  sentSeconds: 0, computeMs: 0, roundTripMs: [], drawn: 0, mode: null, errors: [],
};
window.avmap = log;

// One session: a WebSocket carrying one stream (start … end).
class Session {
  constructor(model, lag, rate, mode) {
    this.model = model; this.lag = lag; this.rate = rate; this.mode = mode;
    this.ready = false; this.queue = []; this.sentAt = new Map(); this.seq = 0;
    this.onDone = null;
    // The log shows the newest session; an older one's last messages (its end's frames) stay its own.
    this.lips = []; this.articulators = []; this.receipts = []; this.roundTripMs = [];
    Object.assign(log, { lips: this.lips, articulators: this.articulators, receipts: this.receipts, roundTripMs: this.roundTripMs,
                         sentSeconds: 0, computeMs: 0, started: null, done: null, closed: null, mode, measured: null });
    bounds = null; traceRanges = []; widened = 0;
    const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
    ws.binaryType = "arraybuffer";
    this.ws = ws;
    ws.onmessage = (e) => this.receive(JSON.parse(e.data));
    ws.onclose = (e) => {
      log.closed = { code: e.code, reason: e.reason };
      if (e.code !== 1000 && e.code !== 1005) show(`connection closed (${e.code}): ${e.reason || "no reason given"}`);
      this.ready = false;
      if (current === this && !this.finished) setState("idle");
    };
  }

  receive(m) {
    const mine = current === this;
    if (m.type === "hello") {
      this.ws.send(JSON.stringify({ type: "start", model: this.model, lag: this.lag, rate: this.rate }));
    } else if (m.type === "started") {
      if (mine) log.started = m;
      this.ready = true;
      for (const chunk of this.queue) this.sendNow(chunk);
      this.queue = [];
      if (this.endPending) this.end();
      setState(this.mode === "file" ? "predicting the file" : "listening");
    } else if (m.type === "frames") {
      const t = performance.now();
      for (let i = 0; i < m.articulators.length; ++i) {
        this.articulators[m.first + i] = m.articulators[i];
        this.lips[m.first + i] = m.lips[i];
      }
      this.receipts.push([t, m.articulators.length]);
      if (mine) log.computeMs += m.compute_ms;
      if (this.sentAt.has(m.seq)) { this.roundTripMs.push(t - this.sentAt.get(m.seq)); this.sentAt.delete(m.seq); }
      if (recording && this.mode === "live") recording.frames.push(...m.articulators);
    } else if (m.type === "done") {
      if (mine) log.done = m;
      this.finished = true;
      this.ws.close(1000);
      if (this.onDone) this.onDone(m);
    }
  }

  // Samples (Float32, ±1) as one binary message of int16.
  send(samples) {
    const pcm = new Int16Array(samples.length);
    for (let i = 0; i < samples.length; ++i) pcm[i] = Math.max(-32768, Math.min(32767, Math.round(samples[i] * 32768)));
    if (recording && this.mode === "live") recording.pcm.push(pcm);
    if (log.keepAudio) (log.audio || (log.audio = [])).push(Array.from(pcm));
    if (this.ready) this.sendNow(pcm); else this.queue.push(pcm);
  }
  sendNow(pcm) {
    this.sentAt.set(++this.seq, performance.now());
    this.ws.send(pcm.buffer);
    if (current === this) log.sentSeconds += pcm.length / this.rate;
  }
  end() {
    if (this.ready) { if (this.ws.readyState === WebSocket.OPEN) this.ws.send(JSON.stringify({ type: "end" })); }
    else this.endPending = true;  // sent after the queued audio once the stream has started
  }
}

let current = null, context = null, microphone = null, recording = null, playback = null;

function show(text) { $("message").textContent = text; if (text) log.errors.push(text); }
function setState(s) {
  log.state = s; $("state").textContent = s;
  $("mic").textContent = s === "listening" ? "Stop microphone" : "Start microphone";
  $("mic").classList.toggle("on", s === "listening");
  $("record").disabled = s !== "listening";
  $("lag").disabled = s === "listening";
}

async function audioContext() {
  if (!context) {
    context = new AudioContext({ latencyHint: "interactive" });
    await context.audioWorklet.addModule("/worklet.js");
  }
  if (context.state === "suspended") await context.resume();
  return context;
}

function chosen() {
  const lag = Math.max(0, Math.min(600, parseInt($("lag").value, 10) || 0));
  return { model: $("model").value, lag };
}

async function startMicrophone() {
  stopAll();
  const ctx = await audioContext();
  let stream;
  try {
    stream = await navigator.mediaDevices.getUserMedia({
      audio: { channelCount: 1, echoCancellation: false, noiseSuppression: false, autoGainControl: false },
    });
  } catch (e) { show(`no microphone: ${e.message}`); return; }
  const { model, lag } = chosen();
  const session = new Session(model, lag, ctx.sampleRate, "live");
  current = session;
  const source = ctx.createMediaStreamSource(stream);
  const node = new AudioWorkletNode(ctx, "avmap-capture");
  const mute = ctx.createGain(); mute.gain.value = 0;
  source.connect(node); node.connect(mute); mute.connect(ctx.destination);
  const block = Math.round(ctx.sampleRate / 50); // 20 ms a message
  let pending = [], count = 0;
  node.port.onmessage = (e) => {
    pending.push(e.data); count += e.data.length;
    if (count < block) return;
    const all = new Float32Array(count);
    let at = 0;
    for (const p of pending) { all.set(p, at); at += p.length; }
    pending = []; count = 0;
    session.send(all);
  };
  microphone = { stream, source, node, mute, session };
  setState("connecting");
}

function stopMicrophone() {
  if (!microphone) return;
  const { stream, source, node, mute, session } = microphone;
  node.port.onmessage = null;
  source.disconnect(); node.disconnect(); mute.disconnect();
  for (const t of stream.getTracks()) t.stop();
  session.end();
  microphone = null;
  if (recording) stopRecording();
  setState("idle");
}

function stopAll() {
  stopMicrophone();
  if (playback) { try { playback.source.stop(); } catch (e) { /* not started */ } playback = null; }
  if (current) { try { current.ws.close(1000); } catch (e) { /* closed */ } current = null; }
}

// A WAV (any rate the browser decodes): its prediction first, sent at up to 8× real time, then played with it.
async function playFile(file, measured = null) {
  stopAll();
  show("");
  setState(`reading ${file.name}`);
  const ctx = await audioContext();
  let buffer;
  try { buffer = await ctx.decodeAudioData(await file.arrayBuffer()); } catch (e) { show(`${file.name}: not audio this browser decodes`); return; }
  const mono = new Float32Array(buffer.length);
  for (let c = 0; c < buffer.numberOfChannels; ++c) {
    const ch = buffer.getChannelData(c);
    for (let i = 0; i < ch.length; ++i) mono[i] += ch[i] / buffer.numberOfChannels;
  }
  const { model, lag } = chosen();
  const session = new Session(model, lag, buffer.sampleRate, "file");
  current = session;
  if (measured) {
    log.measured = measured;
    measured.lips.forEach((row, t) => widen(row, measured.articulators[t]));
  }
  setState("connecting");
  const chunk = Math.round(buffer.sampleRate / 20); // 50 ms a message
  const pace = 1000 / 20 / 8;                        // ms between messages: 8× real time
  const done = new Promise((resolve) => { session.onDone = resolve; });
  for (let at = 0; at < mono.length; at += chunk) {
    if (current !== session) return;
    session.send(mono.subarray(at, Math.min(mono.length, at + chunk)));
    await new Promise((r) => setTimeout(r, pace));
  }
  session.end();
  await done;
  if (current !== session) return;
  setState("playing");
  const source = ctx.createBufferSource();
  source.buffer = buffer; source.connect(ctx.destination);
  playback = { source, start: ctx.currentTime, frames: log.articulators.length };
  source.onended = () => { if (playback && playback.source === source) { playback = null; setState("idle"); } };
  source.start();
}

// A corpus sentence: its recording played as a dropped file, its measured lips beside the predicted ones.
async function playSentence(id) {
  const { model } = chosen();
  const q = `id=${encodeURIComponent(id)}`;
  const [audio, measured] = await Promise.all([fetch(`/api/utterance/audio?${q}`), fetch(`/api/utterance/measured?${q}&model=${encodeURIComponent(model)}`)]);
  if (!audio.ok) { show(`${id}: ${await audio.text()}`); return; }
  const m = measured.ok ? await measured.json() : null;
  if (!measured.ok) show(`${id}: no measured lips: ${await measured.text()}`);
  $("file").value = "";
  await playFile(new File([await audio.blob()], `${id}.wav`), m);
}

// Recording: the microphone's audio and the predicted frames, offered as a WAV and a CSV when it stops.
function startRecording() { recording = { pcm: [], frames: [], rate: context.sampleRate }; $("record").textContent = "Stop recording"; $("record").classList.add("on"); }
function stopRecording() {
  const r = recording; recording = null;
  $("record").textContent = "Record"; $("record").classList.remove("on");
  const samples = r.pcm.reduce((n, p) => n + p.length, 0);
  const wav = new DataView(new ArrayBuffer(44 + 2 * samples));
  const text = (o, s) => { for (let i = 0; i < s.length; ++i) wav.setUint8(o + i, s.charCodeAt(i)); };
  text(0, "RIFF"); wav.setUint32(4, 36 + 2 * samples, true); text(8, "WAVEfmt "); wav.setUint32(16, 16, true);
  wav.setUint16(20, 1, true); wav.setUint16(22, 1, true); wav.setUint32(24, r.rate, true); wav.setUint32(28, 2 * r.rate, true);
  wav.setUint16(32, 2, true); wav.setUint16(34, 16, true); text(36, "data"); wav.setUint32(40, 2 * samples, true);
  let at = 44;
  for (const p of r.pcm) for (const v of p) { wav.setInt16(at, v, true); at += 2; }
  const names = (log.started && log.started.articulators) || [];
  const csv = ["frame," + names.join(",")].concat(r.frames.map((row, i) => `${i},${row.join(",")}`)).join("\n") + "\n";
  const links = $("downloads");
  links.innerHTML = "";
  for (const [name, blob] of [["recording.wav", new Blob([wav.buffer], { type: "audio/wav" })], ["recording.csv", new Blob([csv], { type: "text/csv" })]]) {
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob); a.download = name; a.textContent = name;
    links.appendChild(a);
  }
}

// Drawing, as pipeline/render.cpp: views fitted to the points so far, lips as quadratic Béziers through the sensors.
const canvas = $("view"), g = canvas.getContext("2d");
const W = canvas.width, H = canvas.height, TOP = Math.max(32, Math.floor(H / 18)), VIEWS_BOTTOM = TOP + Math.floor((H - TOP) * 3 / 5);
const views = [
  { x0: 0, y0: TOP, x1: W / 2, y1: VIEWS_BOTTOM, h: 0, v: 1, name: "front" },
  { x0: W / 2, y0: TOP, x1: W, y1: VIEWS_BOTTOM, h: 2, v: 1, name: "profile" },
];
let bounds = null, traceRanges = [];

function point(row, k) { return row[3 * k] === null ? null : [row[3 * k], row[3 * k + 1], row[3 * k + 2]]; }

function widen(row, arts) {
  if (!bounds) bounds = views.map(() => ({ lo: [Infinity, Infinity], hi: [-Infinity, -Infinity] }));
  for (let k = 0; k < 5; ++k) {
    const p = point(row, k);
    if (!p) continue;
    views.forEach((v, i) => {
      const q = [p[v.h], p[v.v]];
      for (let a = 0; a < 2; ++a) { bounds[i].lo[a] = Math.min(bounds[i].lo[a], q[a]); bounds[i].hi[a] = Math.max(bounds[i].hi[a], q[a]); }
    });
  }
  arts.forEach((x, k) => {
    const r = traceRanges[k] || (traceRanges[k] = { lo: Infinity, hi: -Infinity });
    r.lo = Math.min(r.lo, x); r.hi = Math.max(r.hi, x);
  });
}

function fitted(v, i) {
  const b = bounds[i];
  const ch = 0.5 * (b.lo[0] + b.hi[0]), cv = 0.5 * (b.lo[1] + b.hi[1]);
  const rh = Math.max(b.hi[0] - b.lo[0], NOMINAL), rv = Math.max(b.hi[1] - b.lo[1], NOMINAL);
  const scale = 0.8 * Math.min((v.x1 - v.x0) / rh, (v.y1 - v.y0 - 40) / rv);
  return (p) => [0.5 * (v.x0 + v.x1) + scale * (p[v.h] - ch), 0.5 * (v.y0 + v.y1 + 20) - scale * (p[v.v] - cv)];
}

function drawLips(row, colour, width) {
  const measuredCorners = log.started ? log.started.measured_corners : true;
  const [upper, lower, left, right, jaw] = [0, 1, 2, 3, 4].map((k) => point(row, k));
  views.forEach((v, i) => {
    const px = fitted(v, i);
    g.save();
    g.beginPath(); g.rect(v.x0 + 4, v.y0 + 4, v.x1 - v.x0 - 8, v.y1 - v.y0 - 8); g.clip();
    g.strokeStyle = colour; g.fillStyle = colour; g.lineWidth = width; g.lineCap = "round"; g.lineJoin = "round";
    const curve = (a, m, b) => {
      const c = [2 * m[0] - 0.5 * (a[0] + b[0]), 2 * m[1] - 0.5 * (a[1] + b[1])];
      g.beginPath(); g.moveTo(a[0], a[1]); g.quadraticCurveTo(c[0], c[1], b[0], b[1]); g.stroke();
    };
    const line = (pts, w) => { g.lineWidth = w; g.beginPath(); g.moveTo(...pts[0]); for (const p of pts.slice(1)) g.lineTo(...p); g.stroke(); g.lineWidth = width; };
    const dot = (p, d) => { const q = px(p); g.beginPath(); g.arc(q[0], q[1], d / 2, 0, 2 * Math.PI); g.fill(); };
    if (i === 0) {
      curve(px(right), px(upper), px(left));
      curve(px(right), px(lower), px(left));
    } else {
      const corner = [0, 1, 2].map((a) => 0.5 * (left[a] + right[a]));
      line([px(upper), px(corner), px(lower)], width);
    }
    dot(upper, width + 5); dot(lower, width + 5);
    if (measuredCorners) { dot(left, width + 3); dot(right, width + 3); }
    if (jaw) { line([px(lower), px(jaw)], 1); dot(jaw, width + 3); }
    g.restore();
  });
}

function drawTraces(t, fps, centred) {
  const arts = log.started ? log.started.articulators : [];
  if (!arts.length) return;
  const y0 = VIEWS_BOTTOM + 4, strip = Math.floor((H - 4 - y0) / arts.length);
  const first = centred ? t / fps - 0.5 * TRACE_SECONDS : (t + 1) / fps - TRACE_SECONDS;
  const f0 = Math.max(0, Math.floor(first * fps)), f1 = Math.min(log.articulators.length - 1, Math.ceil((first + TRACE_SECONDS) * fps));
  const xOf = (f) => (f / fps - first) / TRACE_SECONDS * W;
  arts.forEach((name, k) => {
    const s0 = y0 + k * strip + 2, s1 = y0 + (k + 1) * strip - 2;
    g.fillStyle = PANEL; g.fillRect(4, s0, W - 8, s1 - s0);
    const r = traceRanges[k];
    if (!r) return;
    const pad = Math.max(0.1 * (r.hi - r.lo), 0.5), lo = r.lo - pad, hi = r.hi + pad;
    const yOf = (x) => s1 - 4 - (x - lo) / (hi - lo) * (s1 - s0 - 8);
    g.strokeStyle = GRID; g.lineWidth = 1; g.beginPath(); g.moveTo(4, yOf(0.5 * (lo + hi))); g.lineTo(W - 4, yOf(0.5 * (lo + hi))); g.stroke();
    g.save(); g.beginPath(); g.rect(4, s0, W - 8, s1 - s0); g.clip();
    const tracks = log.measured ? [[log.measured.articulators, MEASURED], [log.articulators, PREDICTED]] : [[log.articulators, PREDICTED]];
    for (const [rows, colour] of tracks) {
      g.strokeStyle = colour; g.lineWidth = 2; g.beginPath();
      let started = false;
      for (let f = f0; f <= Math.min(f1, rows.length - 1); ++f) {
        const row = rows[f];
        if (!row) { started = false; continue; }
        if (started) g.lineTo(xOf(f), yOf(row[k])); else g.moveTo(xOf(f), yOf(row[k]));
        started = true;
      }
      g.stroke();
    }
    if (centred) { g.strokeStyle = "rgb(235,235,235)"; g.lineWidth = 1.5; g.beginPath(); g.moveTo(W / 2, s0); g.lineTo(W / 2, s1); g.stroke(); }
    g.restore();
    g.fillStyle = "rgb(200,200,205)"; g.font = "12px sans-serif";
    g.fillText(`${name} (mm, ${lo.toFixed(0)} to ${hi.toFixed(0)})`, 12, s0 + 16);
  });
}

let widened = 0;
function frame() {
  requestAnimationFrame(frame);
  for (; widened < log.lips.length; ++widened) if (log.lips[widened]) widen(log.lips[widened], log.articulators[widened]);
  g.fillStyle = BACKGROUND; g.fillRect(0, 0, W, H);
  for (const v of views) { g.fillStyle = PANEL; g.fillRect(v.x0 + 4, v.y0 + 4, v.x1 - v.x0 - 8, v.y1 - v.y0 - 8); }
  g.fillStyle = "rgb(170,170,175)"; g.font = "13px sans-serif";
  g.fillText("front", 12, TOP + 22); g.fillText("profile", W / 2 + 12, TOP + 22);
  g.fillStyle = PREDICTED; g.fillText("predicted", W / 2 + 12, VIEWS_BOTTOM - 36);
  if (log.measured) { g.fillStyle = MEASURED; g.fillText("measured", W / 2 + 12, VIEWS_BOTTOM - 18); }
  g.fillStyle = "rgb(235,235,235)"; g.font = "16px sans-serif";
  g.fillText(log.started ? `${log.started.model} (${log.started.method}), lag ${log.started.lag_frames} frames` : "avmap live", 12, TOP - 10);
  const fps = log.started ? log.started.frame_rate : 60;
  let t = log.lips.length - 1;
  if (playback) t = Math.min(log.lips.length - 1, Math.floor((context.currentTime - playback.start) * fps));
  if (t >= 0 && log.lips[t] && bounds) {
    if (log.measured && log.measured.lips[t]) drawLips(log.measured.lips[t], MEASURED, 3);
    drawLips(log.lips[t], PREDICTED, 3);
    drawTraces(t, fps, !!playback);
    log.drawn += 1;
    log.drawnFrame = t;
  }
  // The figures: frames received in the last second, the latency (the stream's own plus the round trip), the real-time factor.
  const now = performance.now();
  const recent = log.receipts.filter((r) => now - r[0] < 1000).reduce((n, r) => n + r[1], 0);
  $("frames").textContent = String(log.lips.length);
  $("fps").textContent = log.mode === "live" && log.started ? `${recent}/s (model ${fps}/s)` : "–";
  if (log.started) {
    const rt = log.roundTripMs.slice(-50).sort((a, b) => a - b);
    const median = rt.length ? rt[Math.floor(rt.length / 2)] : 0;
    $("latency").textContent = `${(log.started.latency_ms + median).toFixed(0)} ms (stream ${log.started.latency_ms.toFixed(0)} + round trip ${median.toFixed(1)})`;
    $("rtf").textContent = log.computeMs > 0 ? `${(1000 * log.sentSeconds / log.computeMs).toFixed(0)}× real time` : "–";
  }
}

async function init() {
  $("mic").onclick = () => (microphone ? stopMicrophone() : startMicrophone());
  $("record").onclick = () => (recording ? stopRecording() : startRecording());
  $("file").onchange = (e) => { $("sentence").value = ""; if (e.target.files[0]) playFile(e.target.files[0]); };
  const drop = $("drop");
  document.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
  document.addEventListener("dragleave", () => drop.classList.remove("over"));
  document.addEventListener("drop", (e) => {
    e.preventDefault(); drop.classList.remove("over");
    const f = e.dataTransfer.files[0];
    if (f) playFile(f);
  });
  try {
    const r = await (await fetch("/api/models")).json();
    log.models = r.models; log.limits = r.limits;
    for (const m of r.models) {
      const o = document.createElement("option");
      o.value = m.name; o.textContent = `${m.name} (${m.method}, ${m.frame_rate} frames/s)`;
      $("model").appendChild(o);
    }
    const u = await (await fetch("/api/utterances")).json();
    for (const x of u.utterances) {
      const o = document.createElement("option");
      o.value = x.id; o.textContent = `${x.id} (${x.speaker}, ${x.split})${x.text ? ": " + x.text.slice(0, 40) : ""}`;
      $("sentence").appendChild(o);
    }
    $("sentences").hidden = u.utterances.length === 0;
    $("sentence").onchange = (e) => e.target.value && playSentence(e.target.value);
    setState("idle");
  } catch (e) { show(`the server does not answer: ${e.message}`); }
  requestAnimationFrame(frame);
}
init();
