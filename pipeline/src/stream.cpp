#include "avmap/pipeline/stream.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/corpus.hpp"

#include <cmath>
#include <deque>
#include <map>
#include <optional>
#include <vector>

namespace avmap::pipeline {
namespace {

// Appends the frames of `more` to `to` (components, positions, articulators).
void append(AvModel::Prediction& to, const AvModel::Prediction& more) {
  if (more.components.rows() == 0) return;
  for (auto [into, rows] : {std::pair{&to.components, &more.components}, std::pair{&to.positions, &more.positions},
                            std::pair{&to.articulators, &more.articulators}}) {
    const Eigen::Index r = into->rows();
    into->conservativeResize(r + rows->rows(), rows->cols());
    into->bottomRows(rows->rows()) = *rows;
  }
}

}  // namespace

struct AudioStream::State {
  const AvModel& model;
  double input_rate, rate, frame_rate;
  StreamOptions options;
  int pitch_lookahead, offset;
  std::optional<io::Resampler> resampler;
  features::FrameAnalyzer analyzer;
  hmm::StreamingSynthesizer synthesizer;
  std::vector<features::ArticulatorDefinition> articulators;

  // Samples at the model's rate: buffer[i] is sample buffer_offset + i; `valid` samples are surely the
  // recording's (a resampler may have made a few more that its end will cut).
  std::vector<double> buffer;
  Eigen::Index buffer_offset = 0, valid = 0, input_samples = 0;
  bool finished = false;
  Eigen::Index total_frames = -1;  // known at the end

  // Analysed frames [first_kept, analysed); F0 final for frames < resolved.
  std::deque<features::FrameAnalyzer::Frame> frames;
  Eigen::Index first_kept = 0, analysed = 0, resolved = 0;
  Eigen::Index last_voiced = -1;
  double last_voiced_f0 = 0.0;
  Eigen::Index vectors_made = 0;            // audio vectors made (frames < this)
  std::vector<std::vector<double>> held;    // audio vectors kept back until the recording is long enough
  bool long_enough = false;

  AvModel::Prediction out;
  Eigen::Index taken = 0;
  // A normalised model: the audio statistics (the target's, or running sums over the frames so far on
  // top of the prior), and the visual statistics predictions are mapped back with.
  const features::Normalizer* known_audio = nullptr;
  Eigen::RowVectorXd sum, sum_squares;
  double count = 0.0;
  features::Normalizer visual;

  State(const AvModel& m, double in_rate, const StreamOptions& o)
      : model(m), input_rate(in_rate), rate(m.front_end.sample_rate), frame_rate(m.front_end.audio.framing.frame_rate), options(o),
        pitch_lookahead(o.pitch_lookahead < 0 ? o.lag : o.pitch_lookahead), offset(m.front_end.audio.context),
        analyzer(m.front_end.sample_rate, m.front_end.audio), synthesizer(m.synthesis_mapper(), o.lag), articulators(articulator_definitions(m.layout)) {
    if (!(in_rate >= io::kMinSampleRate && in_rate <= io::kMaxSampleRate))
      fail("stream: input sample rate {} Hz is outside {} Hz … {} Hz", in_rate, io::kMinSampleRate, io::kMaxSampleRate);
    if (input_rate != rate) resampler.emplace(input_rate, rate);
    if (m.normalization != Normalization::none) {
      known_audio = m.audio_statistics(options.target);  // this stream's own copy of the options
      visual = m.visual_statistics(options.target);
      const features::Normalizer prior = m.average_audio();
      count = kRunningPriorFrames;
      sum = count * prior.mean;
      sum_squares = count * (prior.scale.array().square() + prior.mean.array().square()).matrix();
    }
  }

  // The raw vector of one frame, normalised as the model was trained (speaker normalisation).
  RowMatrix normalized(RowMatrix raw) {
    if (model.normalization == Normalization::none) return raw;
    if (known_audio) return known_audio->apply(raw);
    sum += raw.row(0);
    sum_squares += raw.row(0).array().square().matrix();
    count += 1.0;
    features::Normalizer running;
    running.mean = sum / count;
    running.scale = (sum_squares / count - running.mean.array().square().matrix()).cwiseMax(0.0).cwiseSqrt();
    for (Eigen::Index i = 0; i < running.scale.size(); ++i)
      if (!(running.scale(i) > 0.0)) running.scale(i) = 1.0;
    return running.apply(raw);
  }

  features::FrameAnalyzer::Frame& frame(Eigen::Index k) { return frames[std::size_t(k - first_kept)]; }

  Eigen::Index frames_known() const {
    return finished ? total_frames : features::frame_count(std::size_t(valid), rate, frame_rate);
  }

  void add_samples(std::span<const double> s) {
    buffer.insert(buffer.end(), s.begin(), s.end());
  }

  // Analyse every frame whose samples are in; resolve F0 and make the audio vectors that are ready.
  void advance() {
    const Eigen::Index known = frames_known();
    while (analysed < known && (finished || analyzer.end(analysed) <= valid)) {
      const Eigen::Index k = analysed;
      const std::span<const double> view(buffer.data(), std::size_t(std::min<Eigen::Index>(Eigen::Index(buffer.size()), valid - buffer_offset)));
      frames.push_back(analyzer.analyze(view, buffer_offset, k, k > 0 ? frame(k - 1).lsf.data() : nullptr));
      ++analysed;
      resolve_pitch(k);
    }
    if (finished)
      while (resolved < analysed) hold(resolved++);
    make_vectors();
    trim();
  }

  void hold(Eigen::Index u) { frame(u).f0 = last_voiced < 0 ? 0.0 : last_voiced_f0; }

  // features::interpolate_unvoiced, with an unvoiced stretch resolved by holding once it has waited pitch_lookahead frames.
  void resolve_pitch(Eigen::Index k) {
    auto& f = frame(k);
    if (f.voiced) {
      for (Eigen::Index u = resolved; u < k; ++u)
        frame(u).f0 = last_voiced < 0 ? f.f0
                                      : last_voiced_f0 + (f.f0 - last_voiced_f0) * double(u - last_voiced) / double(k - last_voiced);
      last_voiced = k;
      last_voiced_f0 = f.f0;
      resolved = k + 1;
      return;
    }
    while (resolved < k + 1 && k - resolved >= pitch_lookahead) hold(resolved++);
  }

  void make_vectors() {
    const int c = offset;
    while (vectors_made < resolved && (finished || vectors_made + c < resolved)) {
      const Eigen::Index t = vectors_made;
      const Eigen::Index last = finished ? total_frames - 1 : resolved - 1;
      // Frames t − c, t, t + c (clamped as with_context clamps) as a three-row recording with context offset 1.
      const Eigen::Index rows[3] = {std::max<Eigen::Index>(t - c, 0), t, std::min<Eigen::Index>(t + c, last)};
      features::AudioFeatures local;
      const auto& a = model.front_end.audio;
      local.pp.resize(3, 2);
      local.lpc.resize(3, a.order);
      local.lsf.resize(3, a.order);
      local.mfcc.resize(3, a.mfcc.coefficients);
      local.pcbf.resize(3, a.pcbf.bands);
      for (int r = 0; r < 3; ++r) {
        const auto& f = frame(rows[r]);
        local.pp(r, 0) = f.log_energy;
        local.pp(r, 1) = f.f0;
        local.lpc.row(r) = f.lpc.transpose();
        local.lsf.row(r) = f.lsf.transpose();
        local.mfcc.row(r) = f.mfcc.transpose();
        local.pcbf.row(r) = f.pcbf.transpose();
      }
      // The middle row's vector alone goes through the LDA and the normalisation.
      const RowMatrix x = model.project_audio(normalized(model.raw_audio_vectors(local, 1).row(1)));
      held.emplace_back(x.data(), x.data() + x.cols());
      ++vectors_made;
    }
    // A recording too short for the context is an error (as offline); until it is known to be long enough, hold back.
    if (!long_enough && frames_known() > 2 * c) long_enough = true;
    if (!long_enough) return;
    for (const auto& v : held) synthesizer.push(v);
    held.clear();
    collect();
  }

  void collect() {
    AvModel::Prediction p;
    p.components = synthesizer.take();
    if (p.components.rows() == 0) return;
    p.positions = model.pca.back_project(p.components);
    if (model.normalization != Normalization::none) p.positions = visual.invert(p.positions);
    p.articulators = features::articulators(p.positions, articulators);
    append(out, p);
  }

  // Drop what no frame still needs: samples before the next frame's support, frames before its context.
  void trim() {
    const Eigen::Index keep_frames = std::max<Eigen::Index>(0, vectors_made - offset);
    while (first_kept < keep_frames && first_kept + 1 < analysed) {
      frames.pop_front();
      ++first_kept;
    }
    const Eigen::Index keep_from = std::min(analyzer.begin(analysed), valid);
    const Eigen::Index drop = keep_from - buffer_offset;
    if (drop > 0 && std::size_t(drop) > buffer.size() / 2 && std::size_t(drop) <= buffer.size()) {
      buffer.erase(buffer.begin(), buffer.begin() + std::ptrdiff_t(drop));
      buffer_offset += drop;
    }
  }
};

AudioStream::AudioStream(const AvModel& model, double input_rate, const StreamOptions& options) {
  if (options.lag < 0) fail("stream: the lag must be at least 0 frames, got {}", options.lag);
  state_ = std::make_unique<State>(model, input_rate, options);
}

AudioStream::~AudioStream() = default;

void AudioStream::push(std::span<const double> samples) {
  State& s = *state_;
  if (s.finished) fail("stream: samples after the end");
  for (std::size_t i = 0; i < samples.size(); ++i)
    if (!std::isfinite(samples[i])) fail("stream: sample {} is NaN or infinite", s.input_samples + Eigen::Index(i));
  s.input_samples += Eigen::Index(samples.size());
  if (s.resampler) {
    std::vector<double> made;
    s.resampler->push(samples, made);
    s.add_samples(made);
    // Output sample i is surely kept if i < round(n · to/from) for the input so far (resample's length).
    const auto sure = Eigen::Index(std::llround(double(s.input_samples) * s.rate / s.input_rate));
    s.valid = std::min<Eigen::Index>(s.buffer_offset + Eigen::Index(s.buffer.size()), sure);
  } else {
    s.add_samples(samples);
    s.valid = s.input_samples;
  }
  s.advance();
}

void AudioStream::finish() {
  State& s = *state_;
  if (s.finished) return;
  if (s.resampler) {
    std::vector<double> made;
    s.resampler->finish(made);
    s.add_samples(made);
    // resample()'s length: round(n · to/from), the end padded with zeros where soxr came out short.
    const auto total = Eigen::Index(std::llround(double(s.input_samples) * s.rate / s.input_rate));
    s.buffer.resize(std::size_t(std::max<Eigen::Index>(total - s.buffer_offset, 0)), 0.0);
    s.valid = total;
  }
  if (s.valid == 0) fail("stream: the audio is empty{}", s.resampler ? fmt::format(" at {} Hz", s.rate) : "");
  s.finished = true;
  s.total_frames = features::frame_count(std::size_t(s.valid), s.rate, s.frame_rate);
  if (auto reason = too_short(s.model.front_end, s.total_frames)) fail("stream: {}", *reason);
  s.advance();
  s.synthesizer.finish();
  s.collect();
}

AvModel::Prediction AudioStream::take() {
  State& s = *state_;
  AvModel::Prediction p = std::move(s.out);
  s.out = {};
  s.taken += p.components.rows();
  return p;
}

Eigen::Index AudioStream::frames_taken() const noexcept { return state_->taken; }

const hmm::StreamingSynthesizer& AudioStream::synthesizer() const noexcept { return state_->synthesizer; }

StreamLatency AudioStream::latency() const noexcept {
  const State& s = *state_;
  StreamLatency l;
  l.lag_frames = s.options.lag;
  l.pitch_frames = s.pitch_lookahead;
  l.context_frames = s.offset;
  l.frame_rate = s.frame_rate;
  // Samples a frame reads beyond its centre (the window's half and YIN's segment), and the resampler's delay.
  l.window_seconds = double(s.analyzer.lookahead()) / s.rate + (s.resampler ? s.resampler->delay() / s.rate : 0.0);
  return l;
}

AvModel::Prediction stream_recording(const AvModel& model, const io::Audio& audio, const StreamOptions& options, std::size_t chunk) {
  if (chunk < 1) fail("stream: chunks of at least one sample, got {}", chunk);
  AudioStream s(model, audio.sample_rate, options);
  AvModel::Prediction all;
  for (std::size_t at = 0; at < audio.samples.size(); at += chunk) {
    s.push(std::span(audio.samples).subspan(at, std::min(chunk, audio.samples.size() - at)));
    append(all, s.take());
  }
  s.finish();
  append(all, s.take());
  return all;
}

AvEvaluation evaluate_streamed(const AvModel& model, const Corpus& corpus, const Dataset& data, const StreamOptions& options,
                               bool mean_filter, int threads, const TargetMap& targets, Processes* processes) {
  std::map<std::string, const Utterance*> by_id;
  for (const auto& u : corpus.utterances) by_id[u.id] = &u;
  return evaluate_av_model(
      model, data, mean_filter, threads,
      [&](std::size_t i, hmm::SynthesisReport*) {
        const auto& id = data.utterances[i].id;
        const auto found = by_id.find(id);
        if (found == by_id.end()) fail("eval: {} is not in {}", id, corpus.name);
        const io::Audio audio = load_utterance(corpus, *found->second, 0.0).audio;
        StreamOptions o = options;
        if (const auto t = targets.find(data.utterances[i].speaker); t != targets.end()) o.target = t->second;
        return stream_recording(model, audio, o);
      },
      targets, processes);
}

}  // namespace avmap::pipeline
