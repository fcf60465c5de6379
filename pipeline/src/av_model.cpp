#include "avmap/pipeline/av_model.hpp"

#include "avmap/io/mapper_file.hpp"
#include "avmap/io/transform_file.hpp"
#include "avmap/kernels/error.hpp"

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

namespace avmap::pipeline {
namespace {

bool is_lda(const std::string& f) { return f == "lda"; }

RowMatrix raw_audio(const features::AudioFeatures& a, const std::string& set, bool context, int offset) {
  return features::feature_matrix(a, features::parse_feature_set(is_lda(set) ? "comb" : set, "features"), context, offset);
}

}  // namespace

RowMatrix AvModel::audio_vectors(const features::AudioFeatures& audio) const {
  RowMatrix x = raw_audio(audio, features, context, context_offset);
  if (lda) x = lda->apply(x);
  return audio_normalizer.apply(x);
}

AvModel::Prediction AvModel::predict(const features::AudioFeatures& audio, hmm::SynthesisReport* report) const {
  Prediction p;
  p.components = mapper.synthesize(audio_vectors(audio), report);
  p.positions = pca.back_project(p.components);
  p.articulators.resize(p.positions.rows(), Eigen::Index(articulator_columns.size()));
  for (std::size_t i = 0; i < articulator_columns.size(); ++i)
    p.articulators.col(Eigen::Index(i)) = p.positions.col(articulator_columns[i].first) - p.positions.col(articulator_columns[i].second);
  return p;
}

AvModel train_av_model(const std::vector<UtteranceStreams>& train, const Corpus& corpus, const DatasetOptions& data,
                       const AvModelOptions& o, const hmm::IterationCallback& on_iteration, hmm::TrainingReport* report) {
  if (train.empty()) fail("train: no training utterances");
  if (!is_lda(o.features)) features::parse_feature_set(o.features, "train");
  AvModel m;
  m.features = o.features;
  m.context = o.context;
  m.context_offset = data.audio.context;
  m.sample_rate = data.sample_rate;
  m.frame_rate = data.audio.framing.frame_rate;
  m.motion_format = corpus.motion_format;
  const VisualLayout layout = visual_layout(corpus.motion_format);
  m.visual_channels = layout.channels;
  for (const auto& a : articulator_columns(layout)) {
    m.articulator_names.push_back(a.name);
    m.articulator_columns.emplace_back(a.plus, a.minus);
  }
  // Visual PCA, fitted on the training visual vectors.
  std::vector<RowMatrix> visual;
  for (const auto& u : train) visual.push_back(u.visual);
  m.pca = features::PrincipalComponents::fit(visual, o.pca_components);
  std::vector<RowMatrix> components;
  for (const auto& v : visual) components.push_back(m.pca.project(v));
  // Audio: feature set, LDA (classes from k-means of the training PCA vectors), normalisation.
  std::vector<RowMatrix> audio;
  for (const auto& u : train) audio.push_back(raw_audio(u.audio, m.features, m.context, m.context_offset));
  if (is_lda(m.features)) {
    const hmm::SequenceSet a = hmm::SequenceSet::concatenate(audio, "train");
    const hmm::SequenceSet v = hmm::SequenceSet::concatenate(components, "train");
    m.lda = features::LinearDiscriminant::fit_to_visual(a.frames(), v.frames(), o.lda_dims, o.lda_codewords,
                                                        o.mapper.initialization.seed);
    for (auto& x : audio) x = m.lda->apply(x);
  }
  m.audio_normalizer = features::Normalizer::fit(audio);
  for (auto& x : audio) x = m.audio_normalizer.apply(x);
  m.mapper = hmm::train_mapper(hmm::SequenceSet::concatenate(audio, "train"), hmm::SequenceSet::concatenate(components, "train"),
                               o.mapper, on_iteration, report);
  return m;
}

void save_av_model(const std::filesystem::path& path, const AvModel& m) {
  nlohmann::json meta = {{"format", "avmap-av-model"},       {"version", kAvModelFormatVersion},
                         {"features", m.features},           {"context", m.context},
                         {"context_offset", m.context_offset}, {"sample_rate", m.sample_rate},
                         {"frame_rate", m.frame_rate},       {"motion_format", m.motion_format},
                         {"visual_channels", m.visual_channels}, {"articulators", m.articulator_names},
                         {"articulator_columns", m.articulator_columns}};
  io::NpzMembers members;
  members.emplace_back("meta", io::format_npy_bytes(meta.dump()));
  io::NpzMembers mapper;
  io::add_mapper_members(mapper, m.mapper);
  for (auto& [name, image] : mapper) members.emplace_back("mapper/" + name, std::move(image));
  io::add_members(members, m.audio_normalizer, "audio/");
  if (m.lda) io::add_members(members, *m.lda, "audio/");
  io::add_members(members, m.pca, "visual/");
  io::write_npz(path, members);
}

AvModel load_av_model(const std::filesystem::path& path) {
  const std::string where = path.string();
  const auto arrays = io::read_npz(path);
  const auto it = arrays.find("meta");
  if (it == arrays.end()) fail("{}: not an avmap audio-visual model (no 'meta')", where);
  AvModel m;
  try {
    const nlohmann::json meta = nlohmann::json::parse(it->second.to_bytes_string(where));
    if (meta.at("format").get<std::string>() != "avmap-av-model")
      fail("{}: not an avmap audio-visual model (format '{}')", where, meta.at("format").get<std::string>());
    const int version = meta.at("version").get<int>();
    if (version != kAvModelFormatVersion)
      fail("{}: model file format version {}; this avmap reads version {}", where, version, kAvModelFormatVersion);
    m.features = meta.at("features").get<std::string>();
    m.context = meta.at("context").get<bool>();
    m.context_offset = meta.at("context_offset").get<int>();
    m.sample_rate = meta.at("sample_rate").get<double>();
    m.frame_rate = meta.at("frame_rate").get<double>();
    m.motion_format = meta.at("motion_format").get<std::string>();
    m.visual_channels = meta.at("visual_channels").get<std::vector<std::string>>();
    m.articulator_names = meta.at("articulators").get<std::vector<std::string>>();
    m.articulator_columns = meta.at("articulator_columns").get<std::vector<std::pair<Eigen::Index, Eigen::Index>>>();
  } catch (const nlohmann::json::exception& e) {
    fail("{}: model header is invalid: {}", where, e.what());
  }
  std::map<std::string, io::NpyArray> mapper;
  for (const auto& [name, array] : arrays)
    if (name.rfind("mapper/", 0) == 0) mapper.emplace(name.substr(7), array);
  m.mapper = io::mapper_from_members(mapper, where);
  m.audio_normalizer = io::normalizer_from(arrays, "audio/", where);
  if (arrays.count("audio/lda_mean")) m.lda = io::lda_from(arrays, "audio/", where);
  m.pca = io::pca_from(arrays, "visual/", where);
  if (m.pca.components.cols() != m.mapper.visual_dim) fail("{}: PCA has {} components, the mapper {}", where, m.pca.components.cols(), m.mapper.visual_dim);
  return m;
}

AvEvaluation evaluate_av_model(const AvModel& model, const std::vector<UtteranceStreams>& utterances, bool mean_filter,
                               int threads) {
  if (utterances.empty()) fail("eval: no utterances");
  AvEvaluation e;
  std::vector<RowMatrix> predicted(utterances.size()), truth(utterances.size());
  e.reports.resize(utterances.size());
  auto predict_all = [&] {
    tbb::parallel_for(std::size_t(0), utterances.size(), [&](std::size_t i) {
      predicted[i] = model.predict(utterances[i].audio, &e.reports[i]).articulators;
      truth[i] = utterances[i].articulators;
    });
  };
  if (threads > 0) tbb::task_arena(threads).execute(predict_all);
  else predict_all();
  for (const auto& u : utterances) e.ids.push_back(u.id);
  e.articulators = features::evaluate(predicted, truth, mean_filter);
  return e;
}

}  // namespace avmap::pipeline
