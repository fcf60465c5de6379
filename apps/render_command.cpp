// avmap render: the predicted lips as a video with the sentence's audio (or a GIF, or a PNG contact sheet).
#include "commands.hpp"
#include "corpus_options.hpp"
#include "output.hpp"

#include "avmap/io/files.hpp"
#include "avmap/io/video.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/av_model_file.hpp"
#include "avmap/pipeline/render.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <memory>
#include <random>
#include <unistd.h>

namespace avmap::apps {
namespace {

struct RenderOptions {
  CorpusOptions corpus;
  std::string model, audio, truth, truth_format, out;
  double truth_rate = 0.0;  // csv truth
  std::vector<std::string> overlays;
  int frames = 12;  // contact sheet
  int width = 960, height = 720;
  double trace_seconds = 3.0;
};

// A font for the captions: DejaVu Sans (fonts-dejavu-core), else none.
std::string caption_font() {
  for (const char* f : {"/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/TTF/DejaVuSans.ttf"})
    if (std::filesystem::exists(f)) return f;
  return {};
}

// A WAV in the temporary folder, removed when this goes.
struct TemporaryWav {
  std::filesystem::path path;
  std::unique_ptr<io::CleanupOnSignal> cleanup;  // removed on SIGINT/SIGTERM too
  explicit TemporaryWav(const io::Audio& audio) {
    std::random_device entropy;
    path = std::filesystem::temp_directory_path() / fmt::format("avmap-render-{}-{:08x}.wav", ::getpid(), entropy());
    cleanup = std::make_unique<io::CleanupOnSignal>(path);
    io::write_wav(path, audio);
  }
  ~TemporaryWav() {
    std::error_code ec;
    std::filesystem::remove(path, ec);
  }
};

// The sides of a contact sheet that ffmpeg encodes (and the memory it takes) stay within this.
constexpr long kMaxSheetSide = 8192;

// The motion format of --truth: --truth-format, else its extension (.ema mocha, .txy xrmb, .csv csv;
// .mat the model's own MAT format).
std::string truth_format(const RenderOptions& o, const pipeline::AvModel& model) {
  const auto& formats = pipeline::motion_formats();
  if (!o.truth_format.empty()) {
    if (std::find(formats.begin(), formats.end(), o.truth_format) == formats.end())
      fail("render: --truth-format '{}' is not a motion format ({})", o.truth_format, fmt::join(formats, ", "));
    return o.truth_format;
  }
  std::string e = std::filesystem::path(o.truth).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (e == ".ema") return "mocha";
  if (e == ".txy") return "xrmb";
  if (e == ".csv") return "csv";
  if (e == ".mat" && (model.motion_format == "stem-e2va" || model.motion_format == "mview")) return model.motion_format;
  if (e == ".mat") return "stem-e2va";
  fail("render: cannot tell the motion format of {} from its name: give --truth-format ({})", o.truth, fmt::join(formats, ", "));
}

void run_render(const RenderOptions& o, const Output& output) {
  const char* who = "render";
  for (const auto& [input, what] : {std::pair{o.model, "model"}, std::pair{o.audio, "audio"}, std::pair{o.truth, "truth"},
                                    std::pair{o.corpus.manifest, "manifest"}})
    io::refuse_output_over_input(who, o.out, input, what);
  for (const auto& overlay : o.overlays) io::refuse_output_over_input(who, o.out, overlay, "overlay model");
  const io::VideoFormat format = io::video_format(o.out);
  if (o.audio.empty() && !o.corpus.given())
    fail("render: give the sentence: --audio FILE (with --truth MOTION to draw the measured lips), or a corpus (--stem-e2va DIR or "
         "--manifest FILE) with --utterance ID");
  if (!o.audio.empty() && o.corpus.given()) fail("render: give --audio FILE or a corpus utterance, not both");
  if (!o.truth.empty() && o.corpus.given()) fail("render: --truth is for --audio; with a corpus the utterance's own motion is drawn");
  if (o.truth.empty() && (!o.truth_format.empty() || o.truth_rate > 0.0)) fail("render: --truth-format and --truth-rate are for --truth");
  if (format == io::VideoFormat::png && (o.frames < 1 || o.frames > 100)) fail("render: --frames takes 1 to 100, got {}", o.frames);
  if (!(o.trace_seconds > 0.0 && o.trace_seconds <= 60.0)) fail("render: --trace-seconds takes (0, 60], got {}", o.trace_seconds);
  if (o.width % 2 || o.height % 2) fail("render: --width and --height must be even (H.264 and the half-size GIF and sheet), got {}x{}", o.width, o.height);
  if (format == io::VideoFormat::png) {
    // The sheet (frames at half size, tiled) within what ffmpeg encodes, checked before anything is drawn.
    const int columns = int(std::ceil(std::sqrt(double(o.frames)))), rows = (o.frames + columns - 1) / columns;
    const long sheet_width = long(columns) * (o.width / 2 + 4), sheet_height = long(rows) * (o.height / 2 + 4);
    if (sheet_width > kMaxSheetSide || sheet_height > kMaxSheetSide)
      fail("render: a contact sheet of {}×{} frames of {}×{} (at half size) is {}×{} pixels, more than {}×{}: give fewer --frames or a "
           "smaller --width/--height",
           columns, rows, o.width, o.height, sheet_width, sheet_height, kMaxSheetSide, kMaxSheetSide);
  }
  io::ffmpeg_program(who);  // before any model is loaded or any audio synthesised

  const pipeline::AvModel model = pipeline::load_av_model(o.model);
  const double rate = model.front_end.audio.framing.frame_rate;
  std::vector<std::pair<std::string, pipeline::AvModel>> overlays;
  for (const auto& path : o.overlays) {
    pipeline::AvModel m = pipeline::load_av_model(path);
    if (m.front_end.audio.framing.frame_rate != rate)
      fail("render: overlay {} has {} frames/s, the model {} {}", path, m.front_end.audio.framing.frame_rate, o.model, rate);
    if (!(m.layout == model.layout)) fail("render: overlay {} has another visual layout than {}", path, o.model);
    overlays.emplace_back(path, std::move(m));
  }

  // The sentence: audio, and the measured motion where there is one.
  std::string id, source;
  io::Audio audio;
  std::optional<io::Motion> motion;
  pipeline::Corpus one;
  if (o.corpus.given()) {
    const pipeline::Corpus corpus = o.corpus.corpus();
    if (o.corpus.utterances.size() != 1)
      fail("render: name one utterance with --utterance ID{}", o.corpus.utterances.empty() ? std::string()
                                                                : fmt::format(" (got {}: {})", o.corpus.utterances.size(), fmt::join(o.corpus.utterances, ", ")));
    if (!(corpus.layout == model.layout))
      fail("render: {} has another visual layout than the model {} (channels {} against {})", corpus.name, o.model,
           fmt::join(corpus.layout.channels, ","), fmt::join(model.layout.channels, ","));
    const auto u = o.corpus.select(corpus, who, "").front();
    auto loaded = pipeline::load_utterance(corpus, u, 0.0, o.corpus.policy.length_tolerance);
    id = u.id;
    source = u.audio.empty() ? u.motion.string() : u.audio.string();
    audio = std::move(loaded.audio);
    motion = std::move(loaded.motion);
  } else {
    id = std::filesystem::path(o.audio).stem().string();
    source = o.audio;
    if (o.truth.empty()) {
      audio = io::read_audio(o.audio);
    } else {
      one.name = o.truth;
      one.motion_format = truth_format(o, model);
      if (one.motion_format == "csv") {
        if (!(o.truth_rate > 0.0 && std::isfinite(o.truth_rate) && o.truth_rate <= 100000.0))
          fail("render: a csv truth needs --truth-rate HZ (its frames per second); its header names the model's channels ({})",
               fmt::join(model.layout.channels, ","));
        one.motion_rate = o.truth_rate;
      } else if (o.truth_rate > 0.0) {
        fail("render: --truth-rate is for a csv truth; a {} file has its own rate", one.motion_format);
      } else if (pipeline::builtin_layout(one.motion_format).channels != model.layout.channels) {
        fail("render: {} is {} motion, whose visual vector ({}) is not the model's ({}): measured lips are drawn in the model's "
             "layout; render the prediction alone, or with a model trained on {} data",
             o.truth, one.motion_format, fmt::join(pipeline::builtin_layout(one.motion_format).channels, ","),
             fmt::join(model.layout.channels, ","), one.motion_format);
      }
      one.layout = model.layout;
      one.utterances = {{id, o.audio, o.truth}};
      auto loaded = pipeline::load_utterance(one, one.utterances.front(), 0.0, o.corpus.policy.length_tolerance);
      audio = std::move(loaded.audio);
      motion = std::move(loaded.motion);
    }
  }
  if (const std::string low = pipeline::low_rate_warning(model.front_end, audio.sample_rate, source); !low.empty()) warn(who, low);

  // Prediction, overlays, measurement: one track each, at the model's frame rate.
  pipeline::RenderScene scene;
  scene.layout = model.layout;
  scene.frame_rate = rate;
  scene.trace_seconds = o.trace_seconds;
  const std::string method(hmm::to_string(model.mapper.method));
  const auto prediction = model.predict(audio, source);
  const Eigen::Index frames = prediction.positions.rows();
  scene.tracks.push_back({fmt::format("predicted ({}, {})", method, std::filesystem::path(o.model).filename().string()),
                          prediction.positions, prediction.articulators, pipeline::track_colour(0), 4});
  if (motion) {
    const io::Motion resampled = io::resample_motion(*motion, rate, frames);
    const RowMatrix positions = pipeline::select_channels(resampled, model.layout.channels, id);
    scene.tracks.push_back({"measured", positions, features::articulators(positions, pipeline::articulator_definitions(model.layout)),
                            pipeline::track_colour(1), 2});
  }
  for (std::size_t i = 0; i < overlays.size(); ++i) {
    const auto& [path, m] = overlays[i];
    const auto p = m.predict(audio, source);
    if (p.positions.rows() != frames)
      fail("render: overlay {} gives {} frames of {}, the model {} (their front ends differ)", path, p.positions.rows(), source, frames);
    scene.tracks.push_back({fmt::format("{} ({})", hmm::to_string(m.mapper.method), std::filesystem::path(path).filename().string()),
                            p.positions, p.articulators, pipeline::track_colour(i + 2), 3});
  }
  std::string methods = method;
  for (const auto& [path, m] : overlays) methods += fmt::format(", {}", hmm::to_string(m.mapper.method));
  scene.caption = fmt::format("{}   {}{}", id, methods, motion ? " against the measured lips" : "");
  const pipeline::LipRenderer renderer(std::move(scene), o.width, o.height, o.model);

  const std::string font = caption_font();
  if (font.empty()) warn(who, "no DejaVu Sans font (fonts-dejavu-core): frames without captions");
  io::VideoOptions v;
  v.width = renderer.width();
  v.height = renderer.height();
  v.frame_rate = rate;
  v.format = format;
  v.filters = renderer.text_filters(font);
  v.name = o.out;
  std::vector<Eigen::Index> which;
  if (format == io::VideoFormat::png) {  // a contact sheet of evenly spaced frames, at half size
    const int columns = int(std::ceil(std::sqrt(double(o.frames)))), rows = (o.frames + columns - 1) / columns;
    for (int k = 0; k < columns * rows; ++k) which.push_back(Eigen::Index(std::llround(double(k) * double(frames - 1) / std::max(1, columns * rows - 1))));
    v.filters += fmt::format("{}scale=iw/2:ih/2,tile={}x{}:padding=4:color=0x1c1d22", v.filters.empty() ? "" : ",", columns, rows);
  } else {
    for (Eigen::Index t = 0; t < frames; ++t) which.push_back(t);
    if (format == io::VideoFormat::gif) v.filters += std::string(v.filters.empty() ? "" : ",") + "scale=iw/2:ih/2";
  }
  std::unique_ptr<TemporaryWav> wav;
  if (format == io::VideoFormat::mp4) {
    wav = std::make_unique<TemporaryWav>(audio);
    v.audio = wav->path;
  }
  std::vector<std::uint8_t> rgb;
  io::write_atomically_with(o.out, [&](const std::filesystem::path& temporary) {
    io::VideoWriter writer(temporary, v);
    for (const Eigen::Index t : which) {
      renderer.draw(t, rgb);
      writer.write(rgb);
    }
    writer.finish();
  });
  const double seconds = double(frames) / rate;
  if (output.json)
    print_json({{"output", o.out}, {"utterance", id}, {"frames", which.size()}, {"seconds", seconds}, {"frame_rate", rate},
                {"tracks", 1 + int(motion.has_value()) + int(overlays.size())}, {"audio", bool(wav)}});
  else if (!output.quiet)
    print_line(format == io::VideoFormat::png
                   ? fmt::format("render: {} frames of {} ({:.2f} s) on a contact sheet in {}", which.size(), id, seconds, o.out)
                   : fmt::format("render: {} frames of {} ({:.2f} s at {} frames/s{}) written to {}", frames, id, seconds, rate,
                                 wav ? ", with its audio" : "", o.out));
}

}  // namespace

void add_render_command(CLI::App& app, const Output& output) {
  auto r = std::make_shared<RenderOptions>();
  CLI::App* c = app.add_subcommand("render", "Animate the predicted lips (MP4 with the audio, GIF, or a PNG contact sheet)");
  c->add_option("--model", r->model, "Model file (avmap train)")->required();
  c->add_option("--audio", r->audio, "Audio file");
  c->add_option("--truth", r->truth, "Measured motion of that audio (drawn over the prediction)");
  c->add_option("--truth-format", r->truth_format, "Format of --truth: stem-e2va | mview | mocha | xrmb | csv (default: from its extension)");
  c->add_option("--truth-rate", r->truth_rate, "Frames per second of a csv --truth (its header names the model's channels)");
  add_corpus_options(c, r->corpus, {"", false, true, true, false});
  c->add_option("--method-overlay", r->overlays, "Further models whose predictions are drawn too");
  c->add_option("--frames", r->frames, "Frames on a PNG contact sheet");
  c->add_option("--trace-seconds", r->trace_seconds, "Seconds of trajectory shown under the cursor");
  c->add_option("--width", r->width, "Frame width (pixels, even)")->check(CLI::Range(160, 4096));
  c->add_option("--height", r->height, "Frame height (pixels, even)")->check(CLI::Range(160, 4096));
  c->add_option("-o,--output", r->out, "out.mp4 | out.gif | out.png")->required();
  c->callback(on_root([r, &output] { run_render(*r, output); }));
}

}  // namespace avmap::apps
