#include "avmap/pipeline/corpus.hpp"

#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <regex>
#include <set>

namespace avmap::pipeline {
namespace {

using nlohmann::json;

// Refuses keys outside `allowed`, naming the first and listing the valid ones.
void check_keys(const json& object, const std::set<std::string>& allowed, std::string_view where, std::string_view what) {
  if (!object.is_object()) fail("{}: {} must be a JSON object", where, what);
  for (const auto& [key, value] : object.items())
    if (!allowed.count(key)) fail("{}: {} has an unknown key '{}' (valid: {})", where, what, key, fmt::join(allowed, ", "));
}

std::string string_field(const json& object, const char* key, std::string_view where, std::string_view what,
                         const std::string& fallback = {}, bool required = false) {
  const auto it = object.find(key);
  if (it == object.end()) {
    if (required) fail("{}: {} has no \"{}\"", where, what, key);
    return fallback;
  }
  if (!it->is_string()) fail("{}: {}: \"{}\" must be a string", where, what, key);
  return it->get<std::string>();
}

VisualLayout layout_from_json(const json& j, std::string_view where) {
  check_keys(j, {"channels", "articulators"}, where, "\"layout\"");
  VisualLayout l;
  try {
    l.channels = j.at("channels").get<std::vector<std::string>>();
    for (const auto& a : j.value("articulators", json::array())) {
      check_keys(a, {"name", "plus", "minus"}, where, "a layout articulator");
      l.articulators.push_back({a.at("name").get<std::string>(), a.at("plus").get<std::string>(), a.at("minus").get<std::string>()});
    }
  } catch (const json::exception& e) {
    fail("{}: invalid \"layout\": {}", where, e.what());
  }
  return l;
}

json layout_to_json(const VisualLayout& l) {
  json articulators = json::array();
  for (const auto& a : l.articulators) articulators.push_back({{"name", a.name}, {"plus", a.plus}, {"minus", a.minus}});
  return {{"channels", l.channels}, {"articulators", articulators}};
}

bool has_builtin_layout(std::string_view format) { return format != "csv"; }

void check_format(const std::string& format, std::string_view where) {
  const auto& formats = motion_formats();
  if (std::find(formats.begin(), formats.end(), format) == formats.end())
    fail("{}: unknown motion_format '{}' (expected one of {})", where, format, fmt::join(formats, ", "));
}

// Fills the corpus-level defaults and checks what a manifest or folder scan produced.
// Why `name` cannot be an utterance id (a file name synth writes, a CSV field), a speaker (a selection
// joins speakers with '+', "all" names every one) or a split; empty when it can.
std::string unsafe_name(std::string_view name, std::string_view kind) {
  const bool id = kind == "utterance id";
  const std::size_t limit = id ? 200 : 100;
  auto allowed = [&](char ch) {
    return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '.' || ch == '-' || (id && ch == '+');
  };
  const std::string rule = fmt::format("{}s are 1 to {} letters, digits and {} (not starting with . or -)", kind, limit,
                                       id ? "'. _ + -'" : "'. _ -'");
  std::string shown;
  for (const char ch : name.substr(0, 60)) shown += std::isprint(static_cast<unsigned char>(ch)) ? std::string(1, ch) : fmt::format("\\x{:02x}", int(static_cast<unsigned char>(ch)));
  if (name.empty() || name.size() > limit || !std::all_of(name.begin(), name.end(), allowed) || name[0] == '.' || name[0] == '-')
    return fmt::format("{} '{}' is not safe: {}", kind, shown, rule);
  if (kind == "speaker" && name == "all") return "speaker 'all' is reserved (--speaker all selects every speaker)";
  return {};
}

void finish_corpus(Corpus& c, std::string_view where) {
  check_format(c.motion_format, where);
  if (c.motion_format == "csv" && !(c.motion_rate > 0.0 && std::isfinite(c.motion_rate)))
    fail("{}: csv motion needs a positive \"motion_rate\" (Hz)", where);
  if (c.layout.channels.empty()) {
    if (!has_builtin_layout(c.motion_format))
      fail("{}: csv motion needs a \"layout\" (the visual channels and articulators; see the README)", where);
    c.layout = builtin_layout(c.motion_format);
  }
  validate(c.layout, where);
  std::set<std::string> ids;
  for (const auto& u : c.utterances) {
    if (u.id.empty()) fail("{}: an utterance has an empty id", where);
    if (const std::string bad = unsafe_name(u.id, "utterance id"); !bad.empty()) fail("{}: {}", where, bad);
    if (!ids.insert(u.id).second) fail("{}: duplicate utterance id '{}'", where, u.id);
    if (u.split.empty()) fail("{}: utterance '{}' has an empty split", where, u.id);
    for (const auto& [value, kind] : {std::pair{&u.speaker, "speaker"}, std::pair{&u.split, "split"}})
      if (const std::string bad = unsafe_name(*value, kind); !bad.empty()) fail("{}: utterance '{}': {}", where, u.id, bad);
  }
  if (c.utterances.empty()) fail("{}: no utterances", where);
}

const std::set<std::string> kAudioExtensions = {".wav", ".flac", ".aif", ".aiff", ".au", ".snd", ".ogg", ".oga", ".caf", ".w64", ".rf64"};

std::string extension_of(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char ch) { return char(std::tolower(ch)); });
  return e;
}

std::string path_list(const std::vector<std::filesystem::path>& paths) {
  std::string out;
  for (const auto& p : paths) out += (out.empty() ? "" : ", ") + p.string();
  return out;
}

std::string motion_extension(std::string_view format) {
  if (format == "stem-e2va" || format == "mview") return ".mat";
  if (format == "mocha") return ".ema";
  if (format == "xrmb") return ".txy";
  return ".csv";
}

}  // namespace

// ---- Corpora ----

std::vector<Utterance> Corpus::select(std::string_view split, const std::vector<std::string>& speakers) const {
  std::vector<Utterance> out;
  for (const auto& u : utterances)
    if ((split.empty() || u.split == split) &&
        (speakers.empty() || std::find(speakers.begin(), speakers.end(), u.speaker) != speakers.end()))
      out.push_back(u);
  return out;
}

std::vector<std::string> Corpus::splits() const {
  std::vector<std::string> out;
  for (const auto& u : utterances)
    if (std::find(out.begin(), out.end(), u.split) == out.end()) out.push_back(u.split);
  return out;
}

std::vector<std::string> speakers_of(const std::string& field) {
  std::vector<std::string> out;
  if (field == "all") return out;
  std::size_t at = 0;
  while (at <= field.size()) {
    const std::size_t end = std::min(field.find('+', at), field.size());
    if (end > at) out.push_back(field.substr(at, end - at));
    at = end + 1;
  }
  return out;
}

std::vector<Utterance> select_utterances(const Corpus& c, std::string_view split, const std::vector<std::string>& selections,
                                         const std::vector<std::string>& ids, std::string_view who) {
  const auto known = c.speakers();
  std::vector<std::string> speakers;
  for (const auto& value : selections) {
    if (value == "all") {
      speakers.clear();
      break;
    }
    const auto named = speakers_of(value);
    if (named.empty()) fail("{}: an empty speaker selection (give a speaker, A+B or all)", who);
    for (const auto& s : named) {
      if (std::find(known.begin(), known.end(), s) == known.end())
        fail("{}: no speaker '{}' in {} (speakers: {}; A+B pools speakers, all selects every one)", who, s, c.name, fmt::join(known, ", "));
      if (std::find(speakers.begin(), speakers.end(), s) == speakers.end()) speakers.push_back(s);
    }
  }
  const auto splits = c.splits();
  if (!split.empty() && std::find(splits.begin(), splits.end(), split) == splits.end())
    fail("{}: no split '{}' in {} (splits: {})", who, split, c.name, fmt::join(splits, ", "));
  auto u = c.select(split, speakers);
  if (!ids.empty()) {
    for (const auto& id : ids)
      if (std::none_of(c.utterances.begin(), c.utterances.end(), [&](const auto& x) { return x.id == id; }))
        fail("{}: no utterance '{}' in {}", who, id, c.name);
    std::erase_if(u, [&](const auto& x) { return std::find(ids.begin(), ids.end(), x.id) == ids.end(); });
  }
  if (u.empty())
    fail("{}: no utterances in split '{}'{}{} of {}", who, split, speakers.empty() ? "" : fmt::format(" for speaker {}", fmt::join(speakers, "+")),
         ids.empty() ? "" : " among the given utterance ids", c.name);
  return u;
}

std::vector<std::string> Corpus::speakers() const {
  std::vector<std::string> out;
  for (const auto& u : utterances)
    if (std::find(out.begin(), out.end(), u.speaker) == out.end()) out.push_back(u.speaker);
  return out;
}

Corpus load_manifest(const std::filesystem::path& path) {
  const std::string name = path.string();
  io::require_regular_file(path);
  const std::filesystem::path base = path.parent_path();
  Corpus c;
  json j;
  try {
    j = json::parse(io::read_file(path));
  } catch (const json::exception& e) {
    fail("{}: invalid manifest: {}", name, e.what());
  }
  check_keys(j, {"name", "motion_format", "motion_rate", "speaker", "layout", "utterances"}, name, "the manifest");
  c.name = string_field(j, "name", name, "the manifest", path.stem().string());
  if (!j.contains("motion_format"))
    fail("{}: the manifest has no \"motion_format\" (one of {})", name, fmt::join(motion_formats(), ", "));
  c.motion_format = string_field(j, "motion_format", name, "the manifest");
  check_format(c.motion_format, name);
  if (j.contains("motion_rate")) {
    if (!j["motion_rate"].is_number()) fail("{}: \"motion_rate\" must be a number (Hz)", name);
    c.motion_rate = j["motion_rate"].get<double>();
  }
  const std::string speaker = string_field(j, "speaker", name, "the manifest", c.name);
  if (j.contains("layout")) c.layout = layout_from_json(j["layout"], name);
  if (!j.contains("utterances") || !j["utterances"].is_array()) fail("{}: the manifest has no \"utterances\" list", name);
  auto resolve = [&](const std::string& p) { return std::filesystem::path(p).is_absolute() ? std::filesystem::path(p) : base / p; };
  std::size_t index = 0;
  for (const auto& e : j["utterances"]) {
    const std::string what = fmt::format("utterance {}", index++);
    check_keys(e, {"id", "audio", "motion", "speaker", "text", "take", "split"}, name, what);
    Utterance u;
    u.id = string_field(e, "id", name, what, {}, true);
    const std::string about = fmt::format("utterance '{}'", u.id);
    u.motion = resolve(string_field(e, "motion", name, about, {}, true));
    const std::string audio = string_field(e, "audio", name, about, {}, c.motion_format != "mview");
    if (!audio.empty()) u.audio = resolve(audio);
    u.speaker = string_field(e, "speaker", name, about, speaker);
    u.text = string_field(e, "text", name, about);
    u.take = string_field(e, "take", name, about);
    u.split = string_field(e, "split", name, about, "train");
    c.utterances.push_back(std::move(u));
  }
  finish_corpus(c, name);
  return c;
}

void save_manifest(const std::filesystem::path& path, const Corpus& c) {
  std::error_code ec;
  const std::filesystem::path base = std::filesystem::absolute(path, ec).parent_path();
  auto relative = [&](const std::filesystem::path& p) {
    if (p.empty()) return std::string();
    const std::filesystem::path a = std::filesystem::absolute(p, ec).lexically_normal();
    const std::filesystem::path r = a.lexically_relative(base);
    return (r.empty() || *r.begin() == "..") ? a.string() : r.string();
  };
  json j = {{"name", c.name}, {"motion_format", c.motion_format}};
  if (c.motion_rate > 0.0) j["motion_rate"] = c.motion_rate;
  if (!has_builtin_layout(c.motion_format) || c.layout != builtin_layout(c.motion_format)) j["layout"] = layout_to_json(c.layout);
  j["utterances"] = json::array();
  for (const auto& u : c.utterances) {
    json e = {{"id", u.id}};
    if (!u.audio.empty()) e["audio"] = relative(u.audio);
    e["motion"] = relative(u.motion);
    e["speaker"] = u.speaker;
    if (!u.text.empty()) e["text"] = u.text;
    if (!u.take.empty()) e["take"] = u.take;
    e["split"] = u.split;
    j["utterances"].push_back(std::move(e));
  }
  io::write_file_atomically(path, j.dump(2) + "\n");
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
  c.layout = builtin_layout(c.motion_format);
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(wavs, ec))
    if (extension_of(entry.path()) == ".wav") files.push_back(entry.path());
  if (ec) fail("{}: cannot list the folder: {}", wavs.string(), ec.message());
  std::sort(files.begin(), files.end());
  static const std::regex id_pattern("(.+)(NE|IJ|MJ|IA|MA|IS|MS)([0-9]{2})");
  std::set<std::string> ids;
  for (const auto& wav : files) {
    const std::string id = wav.stem().string();
    if (const std::string bad = unsafe_name(id, "utterance id"); !bad.empty()) {
      c.notes.push_back(fmt::format("{}: skipped: {}", wav.string(), bad));
      continue;
    }
    std::smatch m;
    if (!std::regex_match(id, m, id_pattern)) {
      c.notes.push_back(fmt::format("{}: not a STEM-E2VA utterance name (speaker, emotion NE|IJ|MJ|IA|MA|IS|MS, two-digit text)",
                                    wav.string()));
      continue;
    }
    if (const std::string bad = unsafe_name(m[1].str(), "speaker"); !bad.empty()) {
      c.notes.push_back(fmt::format("{}: skipped: {}", wav.string(), bad));
      continue;
    }
    Utterance u;
    u.id = id;
    u.audio = wav;
    u.motion = mats / (id + ".mat");
    u.speaker = m[1];
    u.take = m[2];  // emotion code
    u.text = m[3];
    u.split = std::stoi(u.text) >= 13 ? "test" : (u.take == "NE" ? "validation" : "train");
    ids.insert(id);
    c.utterances.push_back(std::move(u));
  }
  for (const auto& entry : std::filesystem::directory_iterator(mats, ec))
    if (extension_of(entry.path()) == ".mat" && !ids.count(entry.path().stem().string()))
      c.notes.push_back(fmt::format("{}: no audio file {}.wav in {}", entry.path().string(), entry.path().stem().string(), wavs.string()));
  std::sort(c.notes.begin(), c.notes.end());
  if (c.utterances.empty()) fail("{}: no utterances", root.string());
  return c;
}

Corpus folder_corpus(const FolderManifestOptions& o) {
  const std::string where = o.folder.string();
  check_format(o.motion_format, "corpus manifest");
  std::error_code ec;
  if (!std::filesystem::is_directory(o.folder, ec)) fail("{}: no such folder", where);
  Corpus c;
  c.name = o.name.empty() ? std::filesystem::absolute(o.folder, ec).lexically_normal().filename().string() : o.name;
  if (c.name.empty()) c.name = "corpus";
  c.motion_format = o.motion_format;
  c.motion_rate = o.motion_rate;
  if (o.layout) c.layout = *o.layout;
  // Files by stem.
  const std::string motion_ext = motion_extension(o.motion_format);
  std::map<std::string, std::vector<std::filesystem::path>> audio, motion;
  for (auto it = std::filesystem::recursive_directory_iterator(o.folder, ec); !ec && it != std::filesystem::recursive_directory_iterator();
       it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    const auto& p = it->path();
    const std::string ext = extension_of(p);
    if (ext == motion_ext) motion[p.stem().string()].push_back(p);
    else if (kAudioExtensions.count(ext)) audio[p.stem().string()].push_back(p);
  }
  if (ec) fail("{}: cannot list the folder: {}", where, ec.message());
  std::vector<std::pair<std::string, std::regex>> rules;
  for (const auto& [split, pattern] : o.split_rules) {
    try {
      rules.emplace_back(split, std::regex(pattern));
    } catch (const std::regex_error& e) {
      fail("corpus manifest: split rule {}={}: not a regular expression ({})", split, pattern, e.what());
    }
  }
  std::optional<std::regex> speaker_pattern;
  if (!o.speaker_pattern.empty()) {
    try {
      speaker_pattern.emplace(o.speaker_pattern);
    } catch (const std::regex_error& e) {
      fail("corpus manifest: speaker pattern '{}': not a regular expression ({})", o.speaker_pattern, e.what());
    }
    if (speaker_pattern->mark_count() < 1) fail("corpus manifest: speaker pattern '{}' has no capture group", o.speaker_pattern);
  }
  const bool needs_audio = o.motion_format != "mview";
  for (const auto& [stem, motions] : motion) {
    if (const std::string bad = unsafe_name(stem, "utterance id"); !bad.empty()) {
      c.notes.push_back(fmt::format("{}: skipped: {}", motions.front().string(), bad));
      continue;
    }
    if (motions.size() > 1) fail("{}: several motion files with the stem '{}': {}", where, stem, path_list(motions));
    const auto a = audio.find(stem);
    if (needs_audio && a == audio.end()) {
      c.notes.push_back(fmt::format("{}: no audio file with the stem '{}'", motions.front().string(), stem));
      continue;
    }
    if (a != audio.end() && a->second.size() > 1) fail("{}: several audio files with the stem '{}': {}", where, stem, path_list(a->second));
    Utterance u;
    u.id = stem;
    u.motion = motions.front();
    if (needs_audio) u.audio = a->second.front();
    u.speaker = o.speaker.empty() ? c.name : o.speaker;
    if (speaker_pattern) {
      std::smatch m;
      if (!std::regex_search(stem, m, *speaker_pattern) || !m[1].matched || m[1].length() == 0)
        fail("corpus manifest: speaker pattern '{}' finds no speaker in '{}'", o.speaker_pattern, stem);
      u.speaker = m[1];
    }
    u.split = o.default_split;
    for (const auto& [split, rule] : rules)
      if (std::regex_match(stem, rule)) {
        u.split = split;
        break;
      }
    c.utterances.push_back(std::move(u));
  }
  for (const auto& [stem, files] : audio)
    if (!motion.count(stem))
      for (const auto& f : files)
        if (needs_audio) c.notes.push_back(fmt::format("{}: no {} motion file with the stem '{}'", f.string(), motion_ext, stem));
  if (c.utterances.empty())
    fail("{}: no {} motion files{} found (searched recursively)", where, motion_ext, needs_audio ? " with audio beside them" : "");
  finish_corpus(c, where);
  return c;
}

}  // namespace avmap::pipeline
