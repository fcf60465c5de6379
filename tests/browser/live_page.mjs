// The live page in a real browser: Debian's chromium, headless, with a fake
// microphone that plays a WAV. Checks that the page connects and receives
// frames at the model's rate and draws them; that a second client and a
// malformed message on a third connection do not disturb the first; that a
// dropped file gives its frames; and that the server goes on. Writes what the
// page logged (the audio it sent, the lip points of every frame it drew from)
// to OUT_DIR/live.json and file_lips.json for check_live.py, which compares
// them with avmap stream; and screenshots, live.png and file.png.
// With SENTENCE=ID in the environment (a server given the corpus) it also plays
// that corpus sentence with its measured lips (OUT_DIR/measured.json, sentence.png).
// Usage: node live_page.mjs URL WAV REFERENCE_CSV OUT_DIR
// (REFERENCE_CSV: avmap stream --input WAV --lag 6 as CSV, for its frame count). Exit 1 on a failed check.
import { chromium } from "playwright-core";
import { readFileSync, writeFileSync } from "node:fs";

const [url, wav, referenceCsv, out] = process.argv.slice(2);
const lines = readFileSync(referenceCsv, "utf8").trim().split("\n");
const reference = lines.slice(1);
const wavSeconds = (() => {  // a canonical 44-byte header: the data over the bytes per second
  const b = readFileSync(wav);
  return (b.length - 44) / b.readUInt32LE(28);
})();

const failures = [];
const check = (ok, what) => { console.log(`${ok ? "ok" : "FAILED"}: ${what}`); if (!ok) failures.push(what); };

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  headless: true,
  args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--autoplay-policy=no-user-gesture-required",
         "--use-fake-ui-for-media-stream", "--use-fake-device-for-media-stream", `--use-file-for-fake-audio-capture=${wav}%noloop`],
});
const summary = {};
try {
  const context = await browser.newContext({ viewport: { width: 1240, height: 860 } });
  const page = await context.newPage();
  page.on("pageerror", (e) => failures.push(`page error: ${e.message}`));
  await page.goto(url);
  await page.waitForFunction(() => window.avmap && window.avmap.state === "idle", null, { timeout: 15000 });
  await page.fill("#lag", "6");
  await page.evaluate(() => { window.avmap.keepAudio = true; });
  await page.click("#mic");
  await page.waitForFunction(() => window.avmap.state === "listening", null, { timeout: 15000 });
  const listening = Date.now();

  // A second client streaming too, and a malformed message on a third connection, while the first listens.
  await new Promise((r) => setTimeout(r, 600));
  const second = await context.newPage();
  await second.goto(url);
  await second.waitForFunction(() => window.avmap && window.avmap.state === "idle", null, { timeout: 15000 });
  // The second client streams the file (one fake microphone at a time keeps Chromium's capture from glitching on 2 cores).
  await second.setInputFiles("#file", wav);
  const malformed = await second.evaluate(() => new Promise((resolve) => {
    const ws = new WebSocket(`ws://${location.host}/ws`);
    ws.onmessage = (e) => { if (JSON.parse(e.data).type === "hello") ws.send("{not json"); };
    ws.onclose = (e) => resolve({ code: e.code, reason: e.reason });
  }));
  summary.malformed = malformed;
  check(malformed.code === 1003 && /JSON/.test(malformed.reason), `a malformed message closes its connection with a reason (${malformed.code} ${malformed.reason})`);

  // Until the file has played, and a little more.
  await new Promise((r) => setTimeout(r, Math.max(0, 1000 * wavSeconds + 1500 - (Date.now() - listening))));
  const live = await page.evaluate(() => ({ audio: window.avmap.audio, rate: window.avmap.started.rate, lips: window.avmap.lips, receipts: window.avmap.receipts, started: window.avmap.started,
                                            drawn: window.avmap.drawn, errors: window.avmap.errors, rtt: window.avmap.roundTripMs }));
  const secondLog = await second.evaluate(() => ({ frames: window.avmap.lips.length, state: window.avmap.state, done: window.avmap.done }));
  await page.screenshot({ path: `${out}/live.png` });
  // Record: a second of the microphone, then its WAV and CSV offered as downloads.
  await page.click("#record");
  await new Promise((r) => setTimeout(r, 1000));
  await page.click("#record");
  const recorded = await page.evaluate(async () => {
    const links = [...document.querySelectorAll("#downloads a")];
    const get = async (name) => { const a = links.find((l) => l.download === name); return a ? (await fetch(a.href)).arrayBuffer() : null; };
    const wav = await get("recording.wav"), csv = await get("recording.csv");
    return { names: links.map((l) => l.download), wavBytes: wav ? wav.byteLength : 0,
             csvLines: csv ? new TextDecoder().decode(csv).trim().split("\n").length : 0, rate: window.avmap.started.rate };
  });
  summary.recorded = recorded;
  check(recorded.wavBytes > 44 + 2 * 0.8 * recorded.rate && recorded.csvLines > 1 + 0.8 * 60,
        `Record offers the last second as recording.wav (${recorded.wavBytes} bytes) and recording.csv (${recorded.csvLines} lines)`);
  await page.click("#mic");
  writeFileSync(`${out}/live.json`, JSON.stringify({ rate: live.rate, audio: [].concat(...live.audio), lips: live.lips }));

  // Frames at the model's rate: over the last 2 s of the listening, the frames received per second.
  const t1 = live.receipts[live.receipts.length - 1][0];
  const recent = live.receipts.filter((r) => r[0] > t1 - 2000);
  const rate = recent.slice(1).reduce((n, r) => n + r[1], 0) / ((recent[recent.length - 1][0] - recent[0][0]) / 1000);
  summary.live = { frames: live.lips.length, frames_per_second: rate, model_rate: live.started.frame_rate, drawn: live.drawn,
                   latency_ms: live.started.latency_ms, median_round_trip_ms: live.rtt.sort((a, b) => a - b)[Math.floor(live.rtt.length / 2)] };
  check(Math.abs(rate - live.started.frame_rate) < 0.15 * live.started.frame_rate, `frames arrive at the model's rate (${rate.toFixed(1)}/s, model ${live.started.frame_rate}/s)`);
  check(live.drawn > 10, `the page drew (${live.drawn} frames drawn)`);
  check(secondLog.done !== null && secondLog.frames === reference.length, `the second client, streaming the file meanwhile, received its ${secondLog.frames} frames`);
  check(live.errors.length === 0, `no error shown on the first page (${live.errors.join("; ")})`);

  // Drop a file: the page predicts it (sent at 8x real time), then plays it with the lips.
  await page.waitForFunction(() => window.avmap.state === "idle", null, { timeout: 10000 });
  await page.setInputFiles("#file", wav);
  await page.waitForFunction(() => window.avmap.mode === "file" && window.avmap.done !== null, null, { timeout: 30000 });
  const dropped = await page.evaluate(() => ({ lips: window.avmap.lips, done: window.avmap.done }));
  await page.waitForFunction(() => window.avmap.state === "playing", null, { timeout: 10000 });
  await new Promise((r) => setTimeout(r, 800));
  await page.screenshot({ path: `${out}/file.png` });
  summary.file = { frames: dropped.lips.length, reference_frames: reference.length };
  check(Math.abs(dropped.lips.length - reference.length) <= 1, `the dropped file gives its ${reference.length} frames (${dropped.lips.length})`);
  writeFileSync(`${out}/file_lips.json`, JSON.stringify(dropped.lips));

  // A corpus sentence: its recording played with the measured lips beside the predicted ones.
  const sentence = process.env.SENTENCE;
  if (sentence) {
    await page.selectOption("#sentence", sentence);
    await page.waitForFunction(() => window.avmap.mode === "file" && window.avmap.done !== null && window.avmap.measured, null, { timeout: 30000 });
    const got = await page.evaluate(() => ({ lips: window.avmap.lips.length, measured: window.avmap.measured }));
    await page.waitForFunction(() => window.avmap.state === "playing", null, { timeout: 10000 });
    await new Promise((r) => setTimeout(r, 1200));
    await page.screenshot({ path: `${out}/sentence.png` });
    writeFileSync(`${out}/measured.json`, JSON.stringify(got.measured));
    summary.sentence = { id: sentence, predicted_frames: got.lips, measured_frames: got.measured.lips.length };
    check(Math.abs(got.measured.lips.length - got.lips) <= 2, `corpus sentence ${sentence}: ${got.lips} predicted and ${got.measured.lips.length} measured frames`);
  }

  // The server went on: it still lists its models.
  const models = await page.evaluate(async () => (await (await fetch("/api/models")).json()).models.length);
  check(models >= 1, "the server still answers");
} finally {
  await browser.close();
}
writeFileSync(`${out}/summary.json`, JSON.stringify(summary, null, 2));
console.log(JSON.stringify(summary));
console.log(failures.length ? `${failures.length} failed` : "all passed");
process.exit(failures.length ? 1 : 0);
