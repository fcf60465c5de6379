// The bundle's file: writing, and reading every version (av_model_file.hpp).
#include "avmap/pipeline/av_model_file.hpp"

#include "avmap/hmm/cmllr.hpp"
#include "avmap/hmm/map_adaptation.hpp"
#include "avmap/hmm/mllr.hpp"
#include "avmap/io/json_fields.hpp"
#include "avmap/io/mapper_file.hpp"
#include "avmap/io/npy.hpp"
#include "avmap/io/transform_file.hpp"
#include "avmap/kernels/error.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <map>

namespace avmap::pipeline {
namespace {

using nlohmann::json;

bool lda_features(const std::string& f) { return f == "lda"; }

}  // namespace

void save_av_model(const std::filesystem::path& path, const AvModel& m) {
  json articulators = json::array();
  for (const auto& a : m.layout.articulators) articulators.push_back({{"name", a.name}, {"plus", a.plus}, {"minus", a.minus}});
  json skipped = json::array();
  for (const auto& s : m.skipped) skipped.push_back({{"id", s.id}, {"reason", s.reason}});
  json speakers = json::array();
  for (const auto& s : m.speakers) speakers.push_back({{"speaker", s.speaker}, {"frames", s.frames}});
  json meta = {{"format", "avmap-av-model"},
                     {"version", kAvModelFormatVersion},
                     {"features", m.features},
                     {"context", m.context},
                     {"lda_dims", m.lda_dims},
                     {"lda_codewords", m.lda_codewords},
                     {"pca_components", m.pca_components},
                     {"front_end", to_json(m.front_end)},
                     {"motion_format", m.motion_format},
                     {"layout", {{"channels", m.layout.channels}, {"articulators", articulators}}},
                     {"corpus", m.corpus},
                     {"trained_on", m.trained_on},
                     {"skipped", skipped},
                     {"normalization", to_string(m.normalization)},
                     {"speakers", speakers}};
  if (m.adaptation) {
    const AudioAdaptation& a = *m.adaptation;
    meta["adaptation"] = {{"method", adaptation_name(a.vtln, a.method)}, {"form", hmm::to_string(a.form)}, {"prior_weight", a.prior_weight},
                          {"source", a.source}, {"frames", a.frames},
                          {"iterations", a.iterations}, {"converged", a.converged}, {"decreases", a.decreases},
                          {"log_likelihood_before", a.log_likelihood_before}, {"log_likelihood_after", a.log_likelihood_after}};
    if (!a.class_transforms.empty()) meta["adaptation"]["classes"] = a.class_transforms.size();
    if (a.vtln) {
      meta["adaptation"]["warp"] = a.warp;
      meta["adaptation"]["warps"] = a.warps;
      meta["adaptation"]["warp_log_likelihoods"] = a.warp_log_likelihoods;
    }
  }
  if (m.sat.rounds > 0) {
    json speakers = json::array();
    for (const auto& s : m.sat_speakers)
      speakers.push_back({{"speaker", s.speaker}, {"frames", s.frames}, {"log_likelihood_before", s.log_likelihood_before},
                          {"log_likelihood_after", s.log_likelihood_after}});
    meta["sat"] = {{"rounds", m.sat.rounds}, {"form", hmm::to_string(m.sat.form)}, {"iterations", m.sat.max_iterations},
                   {"tolerance", m.sat.tolerance}, {"speakers", speakers}};
  }
  if (!m.speaker_warps.empty()) {
    json warps = json::array();
    for (const auto& w : m.speaker_warps)
      warps.push_back({{"speaker", w.speaker}, {"warp", w.warp}, {"frames", w.frames}, {"log_likelihood_unwarped", w.log_likelihood_unwarped},
                       {"log_likelihood_warped", w.log_likelihood_warped}});
    meta["training_warps"] = warps;
  }
  io::NpzMembers members;
  members.emplace_back("meta", io::format_npy_bytes(meta.dump()));
  io::NpzMembers mapper;
  io::add_mapper_members(mapper, m.mapper);
  for (auto& [name, image] : mapper) members.emplace_back("mapper/" + name, std::move(image));
  io::add_members(members, m.audio_normalizer, "audio/");
  if (m.lda) io::add_members(members, *m.lda, "audio/");
  io::add_members(members, m.pca, "visual/");
  for (std::size_t i = 0; i < m.speakers.size(); ++i) {
    io::add_members(members, m.speakers[i].audio, fmt::format("speaker/{}/audio/", i));
    io::add_members(members, m.speakers[i].visual, fmt::format("speaker/{}/visual/", i));
  }
  if (m.adaptation) {
    io::add_members(members, m.adaptation->transform, "adaptation/");
    if (m.adaptation->mean_transform.size() > 0) {
      const RowMatrix w = m.adaptation->mean_transform;
      members.emplace_back("adaptation/mllr_transform", io::format_npy(w.data(), {w.rows(), w.cols()}));
    }
    for (std::size_t r = 0; r < m.adaptation->class_transforms.size(); ++r)
      io::add_members(members, m.adaptation->class_transforms[r], fmt::format("adaptation/class/{}/", r));
    if (!m.adaptation->component_classes.empty()) {
      const std::vector<double> c(m.adaptation->component_classes.begin(), m.adaptation->component_classes.end());
      members.emplace_back("adaptation/component_classes", io::format_npy(c.data(), {std::int64_t(c.size())}));
    }
    if (m.adaptation->variance_transform.size() > 0) {
      const RowMatrix h = m.adaptation->variance_transform;
      members.emplace_back("adaptation/mllr_variance_transform", io::format_npy(h.data(), {h.rows(), h.cols()}));
    }
    if (m.adaptation->adapts_means()) {
      const RowMatrix means = m.adaptation->audio_means;
      members.emplace_back("adaptation/audio_means", io::format_npy(means.data(), {means.rows(), means.cols()}));
    }
  }
  io::write_npz(path, members);
}

namespace {

// Version 1's header: the sample rate, frame rate and context offset of the front end (every other setting
// had its default then) and the layout as channel names and articulator column pairs.
void read_version1(const json& meta, AvModel& m, const std::string& where) {
  m.front_end.sample_rate = io::number_field(meta, "sample_rate", where);
  m.front_end.audio.framing.frame_rate = io::number_field(meta, "frame_rate", where);
  m.front_end.audio.context = io::int_field(meta, "context_offset", where, 1, 100);
  validate(m.front_end, where);
  m.layout.channels = meta.at("visual_channels").get<std::vector<std::string>>();
  const auto names = meta.at("articulators").get<std::vector<std::string>>();
  const auto columns = meta.at("articulator_columns").get<std::vector<std::pair<std::size_t, std::size_t>>>();
  if (names.size() != columns.size()) fail("{}: {} articulator names but {} column pairs", where, names.size(), columns.size());
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (columns[i].first >= m.layout.channels.size() || columns[i].second >= m.layout.channels.size())
      fail("{}: articulator {} refers to a channel outside the visual vector", where, names[i]);
    m.layout.articulators.push_back({names[i], m.layout.channels[columns[i].first], m.layout.channels[columns[i].second]});
  }
}

// Versions 2 and later: the transforms' sizes, the whole front end, the layout by channel names, and
// what the model was trained on.
void read_version2(const json& meta, AvModel& m, const std::string& where) {
  m.lda_dims = io::int_field(meta, "lda_dims", where, 1, 1 << 20);
  m.lda_codewords = io::int_field(meta, "lda_codewords", where, 1, 1 << 20);
  m.pca_components = io::int_field(meta, "pca_components", where, 1, 1 << 20);
  m.front_end = front_end_from_json(meta.at("front_end"), where);
  const json& layout = meta.at("layout");
  m.layout.channels = layout.at("channels").get<std::vector<std::string>>();
  for (const auto& a : layout.at("articulators"))
    m.layout.articulators.push_back({a.at("name").get<std::string>(), a.at("plus").get<std::string>(), a.at("minus").get<std::string>()});
  m.corpus = meta.at("corpus").get<std::string>();
  m.trained_on = meta.at("trained_on").get<std::vector<std::string>>();
  for (const auto& s : meta.at("skipped")) m.skipped.push_back({s.at("id").get<std::string>(), s.at("reason").get<std::string>()});
}

// Version 3: speaker normalisation and the training speakers (their statistics are arrays).
void read_version3(const json& meta, AvModel& m, const std::string& where) {
  m.normalization = parse_normalization(meta.at("normalization").get<std::string>(), where);
  for (const auto& s : meta.at("speakers"))
    m.speakers.push_back({s.at("speaker").get<std::string>(), {}, {}, long(io::integer_field(s, "frames", where, 0, std::int64_t(1) << 53))});
}

// Version 4: the adaptation, when there is one (its transform is arrays).
void read_version4(const json& meta, AvModel& m, const std::string& where) {
  const auto it = meta.find("adaptation");
  if (it == meta.end()) return;
  const json& a = *it;
  AudioAdaptation r;
  r.method = parse_adaptation_method(a.at("method").get<std::string>(), where, r.vtln);
  if (a.contains("classes")) r.class_transforms.resize(std::size_t(io::int_field(a, "classes", where, 2, 4096)));
  if (r.vtln) {
    r.warp = io::number_field(a, "warp", where);
    r.warps = a.at("warps").get<std::vector<double>>();
    r.warp_log_likelihoods = a.at("warp_log_likelihoods").get<std::vector<double>>();
    if (r.warps.size() != r.warp_log_likelihoods.size())
      fail("{}: the adaptation's VTLN grid has {} warps and {} log-likelihoods", where, r.warps.size(), r.warp_log_likelihoods.size());
  }
  r.prior_weight = io::number_field(a, "prior_weight", where);
  r.form = hmm::parse_transform_form(a.at("form").get<std::string>(), where);
  r.source = a.at("source").get<std::string>();
  r.frames = long(io::integer_field(a, "frames", where, 0, std::int64_t(1) << 53));
  r.iterations = io::int_field(a, "iterations", where, 0, 1 << 30);
  r.converged = a.at("converged").get<bool>();
  r.decreases = io::int_field(a, "decreases", where, 0, 1 << 30);
  r.log_likelihood_before = io::number_field(a, "log_likelihood_before", where);
  r.log_likelihood_after = io::number_field(a, "log_likelihood_after", where);
  m.adaptation = std::move(r);
}

// Speaker-adaptive training, when the model had it (version 4 onwards; an optional key).
void read_sat(const json& meta, AvModel& m, const std::string& where) {
  const auto it = meta.find("sat");
  if (it == meta.end()) return;
  const json& s = *it;
  m.sat.rounds = io::int_field(s, "rounds", where, 1, 100);
  m.sat.form = hmm::parse_transform_form(s.at("form").get<std::string>(), where);
  m.sat.max_iterations = io::int_field(s, "iterations", where, 1, 1 << 30);
  m.sat.tolerance = io::number_field(s, "tolerance", where);
  for (const auto& p : s.at("speakers"))
    m.sat_speakers.push_back({p.at("speaker").get<std::string>(), long(io::integer_field(p, "frames", where, 0, std::int64_t(1) << 53)),
                              io::number_field(p, "log_likelihood_before", where), io::number_field(p, "log_likelihood_after", where)});
}

// The training speakers' VTLN warps, when the model was trained with them (an optional key).
void read_training_warps(const json& meta, AvModel& m, const std::string& where) {
  const auto it = meta.find("training_warps");
  if (it == meta.end()) return;
  for (const auto& w : *it) {
    SpeakerWarp s{w.at("speaker").get<std::string>(), io::number_field(w, "warp", where),
                  long(io::integer_field(w, "frames", where, 0, std::int64_t(1) << 53)), io::number_field(w, "log_likelihood_unwarped", where),
                  io::number_field(w, "log_likelihood_warped", where)};
    features::validate_warp(s.warp, where);
    m.speaker_warps.push_back(std::move(s));
  }
}

// The header of any version, into m.
void read_header(const io::NpyArray& member, AvModel& m, const std::string& where) {
  try {
    const json meta = json::parse(member.to_bytes_string(where));
    if (meta.at("format").get<std::string>() != "avmap-av-model")
      fail("{}: not an avmap audio-visual model (format '{}')", where, meta.at("format").get<std::string>());
    const int version = io::int_field(meta, "version", where, 0, 1 << 30);
    if (version < 1 || version > kAvModelFormatVersion)
      fail("{}: model file format version {}; this avmap reads versions 1 to {}", where, version, kAvModelFormatVersion);
    m.features = meta.at("features").get<std::string>();
    check_feature_set_name(m.features, where);
    m.context = meta.at("context").get<bool>();
    m.motion_format = meta.at("motion_format").get<std::string>();
    if (version == 1) read_version1(meta, m, where);
    else read_version2(meta, m, where);
    if (version >= 3) read_version3(meta, m, where);
    if (version >= 4) read_version4(meta, m, where), read_sat(meta, m, where), read_training_warps(meta, m, where);
  } catch (const json::exception& e) {
    fail("{}: model header is invalid: {}", where, e.what());
  }
}

// That the parts read fit together: the LDA and the feature set, normalisation and speakers, the
// dimensions of every statistic, transform and the mapper.
void check_parts(const AvModel& m, const std::string& where) {
  if (const double warp = m.adaptation ? m.adaptation->warp : 1.0; m.front_end.audio.warp != warp)
    fail("{}: the front end's VTLN warp is {}, its adaptation's {}", where, m.front_end.audio.warp, warp);
  if (lda_features(m.features) != m.lda.has_value()) fail("{}: features '{}' {} an LDA", where, m.features, m.lda ? "but the file has" : "without");
  if ((m.normalization == Normalization::none) != m.speakers.empty())
    fail("{}: normalisation '{}' with statistics of {} speakers", where, to_string(m.normalization), m.speakers.size());
  for (const auto& s : m.speakers) {
    const int raw_dims = feature_dims(m.front_end, lda_features(m.features) ? "comb" : m.features, m.context, 0);
    if (s.audio.mean.size() != raw_dims || s.visual.mean.size() != Eigen::Index(m.layout.channels.size()))
      fail("{}: speaker {}'s statistics are over {} audio and {} visual dimensions, the model's features have {} and {}", where, s.speaker,
           s.audio.mean.size(), s.visual.mean.size(), raw_dims, m.layout.channels.size());
  }
  if (m.pca.components.cols() != m.mapper.visual_dim)
    fail("{}: PCA has {} components, the mapper {}", where, m.pca.components.cols(), m.mapper.visual_dim);
  if (m.pca.components.rows() != Eigen::Index(m.layout.channels.size()))
    fail("{}: PCA is over {} channels, the visual layout has {}", where, m.pca.components.rows(), m.layout.channels.size());
  const int audio_dims = m.lda ? int(m.lda->projection.cols()) : feature_dims(m.front_end, m.features, m.context, m.lda_dims);
  if (m.lda && m.lda->projection.rows() != feature_dims(m.front_end, "comb", m.context, 0))
    fail("{}: the LDA projects {} dimensions, COMB under this front end has {}", where, m.lda->projection.rows(),
         feature_dims(m.front_end, "comb", m.context, 0));
  if (m.audio_normalizer.mean.size() != audio_dims || m.mapper.audio_dim != audio_dims)
    fail("{}: the audio features are {}-dimensional, but the normaliser has {} and the mapper {}", where, audio_dims,
         m.audio_normalizer.mean.size(), m.mapper.audio_dim);
}

}  // namespace

AvModel load_av_model(const std::filesystem::path& path) {
  const std::string where = path.string();
  const auto arrays = io::read_npz(path);
  const auto it = arrays.find("meta");
  if (it == arrays.end()) fail("{}: not an avmap audio-visual model (no 'meta')", where);
  AvModel m;
  read_header(it->second, m, where);
  validate(m.layout, where);
  std::map<std::string, io::NpyArray> mapper;
  for (const auto& [name, array] : arrays)
    if (name.rfind("mapper/", 0) == 0) mapper.emplace(name.substr(7), array);
  m.mapper = io::mapper_from_members(mapper, where);
  m.audio_normalizer = io::normalizer_from(arrays, "audio/", where);
  if (arrays.count("audio/lda_mean")) m.lda = io::lda_from(arrays, "audio/", where);
  m.pca = io::pca_from(arrays, "visual/", where);
  for (std::size_t i = 0; i < m.speakers.size(); ++i) {
    m.speakers[i].audio = io::normalizer_from(arrays, fmt::format("speaker/{}/audio/", i), where);
    m.speakers[i].visual = io::normalizer_from(arrays, fmt::format("speaker/{}/visual/", i), where);
  }
  if (m.adaptation) {
    AudioAdaptation& a = *m.adaptation;
    a.transform = io::feature_transform_from(arrays, "adaptation/", m.mapper.audio_dim, where);
    const auto means = arrays.find("adaptation/audio_means");
    if ((means != arrays.end()) != (a.method != AdaptationMethod::cmllr && a.method != AdaptationMethod::none))
      fail("{}: adaptation '{}' {} adapted audio means", where, adaptation_name(a.vtln, a.method), means != arrays.end() ? "with" : "without");
    if (means != arrays.end()) {
      const io::NpyArray& array = means->second;
      if (array.shape.size() != 2 || array.shape[0] != m.mapper.audio_dim || array.shape[1] != m.mapper.audio.components())
        fail("{}: adaptation/audio_means is not {}×{} (the mapper's audio dimensions × components)", where, m.mapper.audio_dim,
             m.mapper.audio.components());
      const std::vector<double> v = array.to_doubles(where);
      a.audio_means = Eigen::Map<const RowMatrix>(v.data(), array.shape[0], array.shape[1]);
      a.mapper = hmm::with_audio_means(m.mapper, a.audio_means);
    }
    const auto w = arrays.find("adaptation/mllr_transform");
    const bool mllr = a.method == AdaptationMethod::mllr || a.method == AdaptationMethod::mllr_variances;
    if ((w != arrays.end()) != mllr)
      fail("{}: adaptation '{}' {} an MLLR transform", where, adaptation_name(a.vtln, a.method), w != arrays.end() ? "with" : "without");
    if (w != arrays.end()) {
      const io::NpyArray& array = w->second;
      const auto d = std::int64_t(m.mapper.audio_dim);
      if (array.shape.size() != 2 || array.shape[0] != d || array.shape[1] != d + 1)
        fail("{}: adaptation/mllr_transform is not {}×{} (the mapper's audio dimensions × one more)", where, d, d + 1);
      const std::vector<double> v = array.to_doubles(where);
      a.mean_transform = Eigen::Map<const RowMatrix>(v.data(), array.shape[0], array.shape[1]);
    }
    if (!a.class_transforms.empty()) {
      if (a.method != AdaptationMethod::cmllr) fail("{}: regression classes with adaptation '{}'", where, adaptation_name(a.vtln, a.method));
      for (std::size_t r = 0; r < a.class_transforms.size(); ++r)
        a.class_transforms[r] = io::feature_transform_from(arrays, fmt::format("adaptation/class/{}/", r), m.mapper.audio_dim, where);
      const auto c = arrays.find("adaptation/component_classes");
      if (c == arrays.end()) fail("{}: regression classes without adaptation/component_classes", where);
      const std::vector<double> v = c->second.to_doubles(where);
      if (c->second.shape.size() != 1 || std::int64_t(v.size()) != m.mapper.audio.components())
        fail("{}: adaptation/component_classes does not hold one class per audio component ({})", where, m.mapper.audio.components());
      for (double x : v) {
        if (!(x >= 0.0 && x < double(a.class_transforms.size())) || x != std::floor(x))
          fail("{}: adaptation/component_classes holds {}, not a class of 0…{}", where, x, a.class_transforms.size() - 1);
        a.component_classes.push_back(int(x));
      }
      a.mapper = hmm::with_class_transforms(m.mapper, a.class_transforms, a.component_classes);
    } else if (arrays.count("adaptation/component_classes")) {
      fail("{}: adaptation/component_classes without regression classes in the header", where);
    }
    const auto h = arrays.find("adaptation/mllr_variance_transform");
    if ((h != arrays.end()) != (a.method == AdaptationMethod::mllr_variances))
      fail("{}: adaptation '{}' {} an MLLR variance transform", where, adaptation_name(a.vtln, a.method), h != arrays.end() ? "with" : "without");
    if (h != arrays.end()) {
      const io::NpyArray& array = h->second;
      const auto d = std::int64_t(m.mapper.audio_dim);
      if (array.shape.size() != 2 || array.shape[0] != d || array.shape[1] != d)
        fail("{}: adaptation/mllr_variance_transform is not {}×{} (the mapper's audio dimensions)", where, d, d);
      const std::vector<double> v = array.to_doubles(where);
      a.variance_transform = Eigen::Map<const RowMatrix>(v.data(), array.shape[0], array.shape[1]);
      if (!a.adapts_means()) fail("{}: an MLLR variance transform without adapted means", where);
      a.mapper = hmm::with_audio_variance_transform(a.mapper, a.variance_transform);
    }
  } else if (arrays.count("adaptation/transform_matrix")) {
    fail("{}: an adaptation transform without its description in the header", where);
  }
  check_parts(m, where);
  return m;
}

}  // namespace avmap::pipeline
