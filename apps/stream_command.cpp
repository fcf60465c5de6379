// avmap stream: lips from audio as it arrives (a file read in chunks, or
// 16-bit PCM on standard input), each frame written as soon as it is decided.
#include "adaptation_options.hpp"
#include "commands.hpp"
#include "output.hpp"
#include "target_options.hpp"
#include "trajectory_csv.hpp"

#include "avmap/io/audio.hpp"
#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/adaptation.hpp"
#include "avmap/pipeline/av_model_file.hpp"
#include "avmap/pipeline/stream.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <chrono>
#include <cstring>
#include <cstdio>
#include <memory>
#include <vector>

#include <unistd.h>

namespace avmap::apps {
namespace {

struct StreamCommandOptions {
  std::string model, input, out, format = "csv";
  double rate = 0.0;  // raw PCM on standard input
  bool rate_given = false;
  int channels = 1;
  int lag = 6;
  int pitch_lookahead = -1;
  int chunk = 1024;
  std::string target_speaker;
  AdaptationFlags adaptation;  // --adapt-seconds S > 0: adapt to the stream's own first S seconds
};

// Where the frames go: standard output, flushed after every batch, or a file that appears whole at the end.
class Sink {
 public:
  explicit Sink(std::FILE* file) : file_(file) {}
  void write(const std::string& text) {
    if (text.empty()) return;
    if (std::fwrite(text.data(), 1, text.size(), file_) != text.size() || std::fflush(file_) != 0)
      fail("stream: cannot write the output: {}", std::strerror(errno));
  }

 private:
  std::FILE* file_;
};

std::string json_rows(const pipeline::AvModel& model, const pipeline::AvModel::Prediction& p, Eigen::Index first) {
  std::string out;
  const double rate = model.front_end.audio.framing.frame_rate;
  const auto row = [](const RowMatrix& m, Eigen::Index t) { return std::vector<double>(m.row(t).data(), m.row(t).data() + m.cols()); };
  for (Eigen::Index t = 0; t < p.components.rows(); ++t)
    out += nlohmann::json({{"frame", first + t}, {"time", double(first + t) / rate}, {"components", row(p.components, t)},
                           {"positions", row(p.positions, t)}, {"articulators", row(p.articulators, t)}})
               .dump() +
           "\n";
  return out;
}

void run_stream(const StreamCommandOptions& o, const Output& output) {
  if (o.format != "csv" && o.format != "jsonl") fail("stream: --format takes csv or jsonl, got '{}'", o.format);
  if (o.chunk < 1 || o.chunk > (1 << 24)) fail("stream: --chunk takes 1 to {} samples, got {}", 1 << 24, o.chunk);
  const bool from_stdin = o.input.empty() || o.input == "-";
  if (o.rate_given && !(std::isfinite(o.rate) && o.rate >= io::kMinSampleRate && o.rate <= io::kMaxSampleRate))
    fail("stream: --rate takes a sample rate of {} to {} Hz, got {}", io::kMinSampleRate, io::kMaxSampleRate, o.rate);
  if (from_stdin && ::isatty(0))
    fail("stream: standard input is a terminal: pipe audio into it (e.g. arecord … | avmap stream --model M --input - --rate 16000) or "
         "give --input FILE");
  io::refuse_output_over_input("stream", o.out, o.model, "model");
  if (!from_stdin) io::refuse_output_over_input("stream", o.out, o.input, "audio");
  if (!from_stdin && o.rate_given) fail("stream: --rate is for raw PCM on standard input; {} has its own header", o.input);
  pipeline::AvModel model = pipeline::load_av_model(o.model);
  const bool self_adapting = o.adaptation.options.seconds > 0.0;
  const pipeline::AdaptationOptions adaptation = o.adaptation.resolve("stream");
  io::AudioSource source = from_stdin ? (o.rate_given ? io::AudioSource::open_raw(0, "standard input", o.rate, o.channels)
                                                      : io::AudioSource::open_descriptor(0, "standard input"))
                                      : io::AudioSource::open_file(o.input);
  pipeline::StreamOptions so;
  so.lag = o.lag;
  so.pitch_lookahead = o.pitch_lookahead;
  so.target = resolve_target(model, o.target_speaker, "stream");
  // Self-adaptation: the first S seconds are read and held, the adaptation estimated on them (as `adapt --audio`
  // estimates it on a recording of those seconds), and the stream then starts from the first sample with it.
  std::vector<double> held;
  if (self_adapting) {
    // Read a chunk at a time (the held audio grows with what the input holds, never with S alone).
    const double wanted = std::floor(adaptation.seconds * source.sample_rate());
    std::vector<double> chunk(std::size_t(o.chunk));
    while (double(held.size()) < wanted) {
      const auto room = std::size_t(std::min(double(chunk.size()), wanted - double(held.size())));
      const std::size_t n = source.read(std::span(chunk).first(room));
      if (n == 0) break;
      held.insert(held.end(), chunk.begin(), chunk.begin() + std::ptrdiff_t(n));
    }
    try {
      const io::Audio start{held, source.sample_rate()};
      const pipeline::AvModel plain = model.unadapted();
      const features::WarpableAudioFeatures f = pipeline::warpable_audio_features(plain.front_end, start, source.name());
      if (auto reason = pipeline::too_short(plain.front_end, f.frames())) fail("{}", *reason);
      pipeline::AdaptationOptions all = adaptation;
      all.seconds = 0.0;  // all of what was held
      model.adapt(pipeline::estimate_adaptation(plain, std::vector{&f}, all,
                                                fmt::format("the first {:.1f} s of {}", start.seconds(), source.name()), so.target));
    } catch (const Error& e) {
      fail("{}: adapting to its first {:g} s: {}", source.name(), adaptation.seconds, e.what());
    }
    if (!output.quiet && !output.json)
      std::fprintf(stderr, "stream: adapted (%s) to %s: log-likelihood per frame %.3f → %.3f\n", describe(*model.adaptation).c_str(),
                   model.adaptation->source.c_str(), model.adaptation->log_likelihood_before, model.adaptation->log_likelihood_after);
  }
  pipeline::AudioStream stream(model, source.sample_rate(), so);
  if (const std::string low = pipeline::low_rate_warning(model.front_end, source.sample_rate(), source.name()); !low.empty())
    warn("stream", low);
  // What a normalised model predicts with, before the first frame (the summary at the end repeats it).
  const std::string statistics = model.normalization == pipeline::Normalization::none
                                     ? std::string()
                                     : model.describe(so.target, "audio by running estimates from the training speakers' average");
  if (!statistics.empty() && !output.quiet && !output.json)
    std::fprintf(stderr, "stream: %s normalisation: %s\n", std::string(pipeline::to_string(model.normalization)).c_str(), statistics.c_str());

  const auto started = std::chrono::steady_clock::now();
  std::size_t samples = 0;
  const auto run = [&](Sink& sink) {
    if (o.format == "csv") sink.write(trajectory_csv_header(model));
    const auto drain = [&] {
      const Eigen::Index first = stream.frames_taken();
      const auto p = stream.take();
      sink.write(o.format == "csv" ? trajectory_csv_rows(model, p, first) : json_rows(model, p, first));
    };
    std::vector<double> buffer(std::size_t(o.chunk));
    // The stream's own errors (a short recording, a bad sample) name the input.
    const auto step = [&](auto&& f) {
      try {
        f();
      } catch (const Error& e) {
        fail("{}: {}", source.name(), e.what());
      }
    };
    if (!held.empty()) {  // the audio the adaptation was estimated on, streamed first
      samples += held.size();
      step([&] { stream.push(held); });
      drain();
    }
    for (std::size_t n; (n = source.read(buffer)) > 0;) {
      samples += n;
      step([&] { stream.push(std::span(buffer).first(n)); });
      drain();
    }
    step([&] { stream.finish(); });
    drain();
  };
  if (o.out.empty()) {
    Sink sink(stdout);
    run(sink);
  } else {
    io::write_atomically_with(o.out, [&](const std::filesystem::path& temporary) {
      std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(temporary.c_str(), "wb"), &std::fclose);
      if (!file) fail("{}: cannot write: {}", o.out, std::strerror(errno));
      Sink sink(file.get());
      run(sink);
      if (std::fclose(file.release()) != 0) fail("{}: cannot write: {}", o.out, std::strerror(errno));
    });
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  const double seconds = double(samples) / source.sample_rate();
  const pipeline::StreamLatency l = stream.latency();
  const auto& synth = stream.synthesizer();
  if (output.quiet) return;
  if (output.json) {
    nlohmann::json j = {{"stream", source.name()}, {"frames", stream.frames_taken()}, {"audio_seconds", seconds}, {"wall_seconds", wall},
                        {"real_time_factor", wall > 0 ? seconds / wall : 0.0}, {"latency_ms", 1000.0 * l.seconds()},
                        {"lag_frames", l.lag_frames}, {"pitch_lookahead_frames", l.pitch_frames}, {"context_frames", l.context_frames},
                        {"window_ms", 1000.0 * l.window_seconds}, {"method", hmm::to_string(model.mapper.method)}};
    if (model.normalization != pipeline::Normalization::none)
      j["normalization"] = {{"mode", pipeline::to_string(model.normalization)}, {"statistics", statistics}};
    if (hmm::refines(model.mapper.method))
      j["hmmi"] = {{"windows", synth.hmmi_windows()}, {"iterations", synth.hmmi_iterations()}};
    if (!o.out.empty()) j["output"] = o.out;
    if (self_adapting) j["adaptation"] = adaptation_json(*model.adaptation, model.front_end.audio.framing.frame_rate);
    std::fprintf(stderr, "%s\n", j.dump().c_str());
  } else {
    std::fprintf(stderr,
                 "stream: %lld frames (%.2f s of audio) in %.3f s: %.0fx real time; latency %.0f ms (lag %d + pitch look-ahead %d + "
                 "context %d frames at %g frames/s, and %.1f ms of analysis window)%s%s\n",
                 static_cast<long long>(stream.frames_taken()), seconds, wall, wall > 0 ? seconds / wall : 0.0, 1000.0 * l.seconds(),
                 l.lag_frames, l.pitch_frames, l.context_frames, l.frame_rate, 1000.0 * l.window_seconds, o.out.empty() ? "" : "; written to ",
                 o.out.c_str());
  }
}

}  // namespace

void add_stream_command(CLI::App& app, const Output& output) {
  auto s = std::make_shared<StreamCommandOptions>();
  CLI::App* c = app.add_subcommand("stream", "Lips from audio as it arrives: each frame written as soon as it is decided");
  c->add_option("--model", s->model, "Model file (avmap train)")->required();
  c->add_option("--input", s->input, "Audio file, or - for standard input (a WAV, or raw 16-bit PCM with --rate)");
  c->add_option("--rate", s->rate, "Sample rate of raw 16-bit little-endian PCM on standard input (Hz)")->each([s](const std::string&) {
    s->rate_given = true;
  });
  c->add_option("--channels", s->channels, "Channels of that raw PCM (averaged)")->check(CLI::Range(1, 1024));
  c->add_option("--lag", s->lag, "Frames the mapper looks ahead before deciding one (6 = 100 ms at 60 frames/s)")->check(CLI::Range(0, 100000000));
  c->add_option("--pitch-lookahead", s->pitch_lookahead, "Frames an unvoiced stretch waits for the next voiced frame (default: the lag)")
      ->check(CLI::Range(0, 100000000));
  c->add_option("--chunk", s->chunk, "Samples read at a time");
  add_target_option(c, s->target_speaker);
  add_adaptation_options(c, s->adaptation);
  c->add_option("--format", s->format, "csv (as synth writes) or jsonl (full precision)");
  c->add_option("-o,--output", s->out, "File for the frames, complete at the end (default: standard output, as they come)");
  c->callback(on_root([s, &output] { run_stream(*s, output); }));
}

}  // namespace avmap::apps
