#include "avmap/pipeline/corpus.hpp"

#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <set>

namespace avmap::pipeline {
namespace {
const std::set<std::string> kFormats = {"stem-e2va", "mview", "mocha", "xrmb", "csv"};
}

std::vector<Utterance> Corpus::select(std::string_view split, std::string_view speaker) const {
  std::vector<Utterance> out;
  for (const auto& u : utterances)
    if (u.split == split && (speaker.empty() || u.speaker == speaker)) out.push_back(u);
  return out;
}

Corpus load_manifest(const std::filesystem::path& path) {
  const std::string name = path.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) fail("{}: no such file", name);
  const std::filesystem::path base = path.parent_path();
  Corpus c;
  try {
    const nlohmann::json j = nlohmann::json::parse(io::read_file(path));
    c.name = j.value("name", path.stem().string());
    c.motion_format = j.at("motion_format").get<std::string>();
    if (!kFormats.count(c.motion_format)) fail("{}: unknown motion_format '{}'", name, c.motion_format);
    c.motion_rate = j.value("motion_rate", 0.0);
    if (c.motion_format == "csv" && !(c.motion_rate > 0.0)) fail("{}: csv motion needs a positive motion_rate", name);
    std::set<std::string> ids;
    for (const auto& e : j.at("utterances")) {
      Utterance u;
      u.id = e.at("id").get<std::string>();
      if (!ids.insert(u.id).second) fail("{}: duplicate utterance id '{}'", name, u.id);
      auto resolve = [&](const std::string& p) { return std::filesystem::path(p).is_absolute() ? std::filesystem::path(p) : base / p; };
      u.audio = resolve(e.at("audio").get<std::string>());
      u.motion = resolve(e.at("motion").get<std::string>());
      u.speaker = e.value("speaker", "");
      u.text = e.value("text", "");
      u.take = e.value("take", "");
      u.split = e.value("split", "");
      c.utterances.push_back(std::move(u));
    }
  } catch (const nlohmann::json::exception& e) {
    fail("{}: invalid manifest: {}", name, e.what());
  }
  if (c.utterances.empty()) fail("{}: no utterances", name);
  return c;
}

void save_manifest(const std::filesystem::path& path, const Corpus& c) {
  nlohmann::json j = {{"name", c.name}, {"motion_format", c.motion_format}, {"utterances", nlohmann::json::array()}};
  if (c.motion_rate > 0.0) j["motion_rate"] = c.motion_rate;
  for (const auto& u : c.utterances)
    j["utterances"].push_back({{"id", u.id}, {"audio", u.audio.string()}, {"motion", u.motion.string()}, {"speaker", u.speaker},
                               {"text", u.text}, {"take", u.take}, {"split", u.split}});
  io::write_file_atomically(path, j.dump(2));
}

Corpus stem_e2va(const std::filesystem::path& root) {
  const auto wavs = root / "wavfiles";
  const auto mats = root / "matfiles";
  std::error_code ec;
  if (!std::filesystem::is_directory(wavs, ec) || !std::filesystem::is_directory(mats, ec))
    fail("{}: not a STEM-E2VA folder (expected wavfiles/ and matfiles/)", root.string());
  Corpus c;
  c.name = "STEM-E2VA";
  c.motion_format = "stem-e2va";
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(wavs))
    if (entry.path().extension() == ".wav") files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  for (const auto& wav : files) {
    const std::string id = wav.stem().string();
    if (id.size() < 5) continue;
    Utterance u;
    u.id = id;
    u.audio = wav;
    u.motion = mats / (id + ".mat");
    if (!std::filesystem::is_regular_file(u.motion, ec)) fail("{}: no motion file for {}", u.motion.string(), id);
    u.text = id.substr(id.size() - 2);
    u.take = id.substr(id.size() - 4, 2);  // emotion code: NE, IJ, MJ, IA, MA, IS, MS
    u.speaker = id.substr(0, id.size() - 4);
    const int text = std::stoi(u.text);
    u.split = text >= 13 ? "test" : (u.take == "NE" ? "validation" : "train");
    c.utterances.push_back(std::move(u));
  }
  if (c.utterances.empty()) fail("{}: no utterances", root.string());
  return c;
}

LoadedUtterance load_utterance(const Corpus& corpus, const Utterance& u, double audio_rate, double tolerance) {
  LoadedUtterance out;
  if (corpus.motion_format == "mview") {
    io::Audio embedded;
    out.motion = io::read_mview(u.motion, &embedded);
    out.audio = u.audio.empty() || u.audio == u.motion ? embedded : io::read_audio(u.audio);
    if (out.audio.sample_rate != audio_rate) {
      out.audio.samples = io::resample(out.audio.samples, out.audio.sample_rate, audio_rate);
      out.audio.sample_rate = audio_rate;
    }
  } else {
    out.audio = io::read_audio(u.audio, audio_rate);
    if (corpus.motion_format == "stem-e2va") out.motion = io::read_stem_e2va(u.motion);
    else if (corpus.motion_format == "mocha") out.motion = io::read_mocha_ema(u.motion);
    else if (corpus.motion_format == "xrmb") out.motion = io::read_xrmb(u.motion);
    else out.motion = io::read_marker_csv(u.motion, corpus.motion_rate);
  }
  const double a = out.audio.seconds(), m = out.motion.seconds();
  if (std::abs(a - m) > tolerance)
    fail("{}: audio {} lasts {:.3f} s but motion {} lasts {:.3f} s (difference {:.3f} s, tolerance {:.3f} s)", u.id,
         u.audio.string(), a, u.motion.string(), m, std::abs(a - m), tolerance);
  // Align deterministically: both start at 0 and are cut to the shorter.
  const double seconds = std::min(a, m);
  out.audio.samples.resize(std::size_t(std::llround(seconds * out.audio.sample_rate)));
  const auto motion_frames = std::min<Eigen::Index>(out.motion.samples.rows(), Eigen::Index(std::llround(seconds * out.motion.rate)));
  out.motion.samples.conservativeResize(std::max<Eigen::Index>(motion_frames, 1), Eigen::NoChange);
  return out;
}

VisualLayout visual_layout(std::string_view format) {
  auto xyz = [](std::initializer_list<const char*> sensors, std::initializer_list<const char*> axes) {
    std::vector<std::string> names;
    for (const char* s : sensors)
      for (const char* a : axes) names.push_back(std::string(s) + "_" + a);
    return names;
  };
  VisualLayout l;
  if (format == "stem-e2va") {
    l.channels = xyz({"UL", "LL", "LC", "RC"}, {"x", "y", "z"});
    l.articulators = {{"MH", "UL_z", "LL_z"}, {"MW", "LC_y", "RC_y"}};
  } else if (format == "mocha") {
    l.channels = xyz({"UL", "LL", "LI"}, {"x", "y"});
    l.articulators = {{"MH", "UL_y", "LL_y"}, {"CH", "UI_y", "LI_y"}};
  } else if (format == "xrmb") {
    l.channels = xyz({"UL", "LL", "MNI"}, {"x", "y"});
    l.articulators = {{"MH", "UL_y", "LL_y"}};
  } else if (format == "mview") {
    l.channels = xyz({"UL", "LL", "ML", "JAW"}, {"x", "y", "z"});
    l.articulators = {{"MH", "UL_z", "LL_z"}, {"CH", "UL_z", "JAW_z"}};
  } else {
    fail("visual_layout: no built-in visual layout for motion format '{}'", format);
  }
  return l;
}

std::vector<ArticulatorColumns> articulator_columns(const VisualLayout& layout) {
  auto find = [&](const std::string& name) {
    for (std::size_t i = 0; i < layout.channels.size(); ++i)
      if (layout.channels[i] == name) return Eigen::Index(i);
    return Eigen::Index(-1);
  };
  std::vector<ArticulatorColumns> out;
  for (const auto& a : layout.articulators) {
    const Eigen::Index plus = find(a.plus), minus = find(a.minus);
    if (plus >= 0 && minus >= 0) out.push_back({a.name, plus, minus});
  }
  return out;
}

RowMatrix select_channels(const io::Motion& motion, const std::vector<std::string>& names, std::string_view where) {
  RowMatrix out(motion.samples.rows(), Eigen::Index(names.size()));
  for (std::size_t i = 0; i < names.size(); ++i) out.col(Eigen::Index(i)) = motion.samples.col(motion.channel(names[i], where));
  return out;
}

}  // namespace avmap::pipeline
