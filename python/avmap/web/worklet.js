// The microphone's samples, as they arrive, to the page: one copy of each
// 128-sample block of the first channel (the page mixes nothing: getUserMedia
// asks for one channel).
class Capture extends AudioWorkletProcessor {
  process(inputs) {
    const channel = inputs[0] && inputs[0][0];
    if (channel && channel.length) this.port.postMessage(channel.slice(0));
    return true;
  }
}
registerProcessor("avmap-capture", Capture);
