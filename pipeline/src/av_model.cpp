#include "avmap/pipeline/av_model.hpp"

#include "avmap/pipeline/distributed.hpp"
#include "avmap/pipeline/rank_bytes.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/hmm/threads.hpp"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <limits>

namespace avmap::pipeline {
namespace {

// A synthesis report and a prediction as bytes, for the ranks that share synth and eval (rank_bytes.hpp).
void put_report(std::string& out, const hmm::SynthesisReport& r) {
  const std::int64_t ints[3] = {r.hmmi_iterations, r.hmmi_converged ? 1 : 0, r.hmmi_decreases};
  detail::put(out, ints, sizeof ints);
  detail::put_values<double>(out, r.log_likelihoods);
}
hmm::SynthesisReport get_report(detail::ByteReader& in) {
  std::int64_t ints[3];
  in.get(ints, sizeof ints);
  hmm::SynthesisReport r;
  r.hmmi_iterations = int(ints[0]), r.hmmi_converged = ints[1] != 0, r.hmmi_decreases = int(ints[2]);
  r.log_likelihoods = in.values<double>();
  return r;
}
void put_prediction(std::string& out, const RowMatrix& components, const RowMatrix& positions, const RowMatrix& articulators) {
  for (const RowMatrix* m : {&components, &positions, &articulators}) detail::put_matrix(out, *m);
}
AvModel::Prediction get_prediction(detail::ByteReader& in) {
  AvModel::Prediction p;
  for (RowMatrix* m : {&p.components, &p.positions, &p.articulators}) *m = in.matrix();
  return p;
}

bool is_lda(const std::string& f) { return f == "lda"; }

RowMatrix raw_audio(const features::AudioFeatures& a, const std::string& set, bool context, int offset) {
  return features::feature_matrix(a, features::parse_feature_set(is_lda(set) ? "comb" : set, "features"), context, offset);
}

}  // namespace

std::string_view to_string(Normalization n) noexcept {
  switch (n) {
    case Normalization::none: return "none";
    case Normalization::speaker: return "speaker";
    case Normalization::utterance: return "utterance";
  }
  return "none";
}

Normalization parse_normalization(std::string_view text, std::string_view who) {
  for (auto n : {Normalization::none, Normalization::speaker, Normalization::utterance})
    if (text == to_string(n)) return n;
  fail("{}: unknown normalisation '{}' (expected none, speaker or utterance)", who, text);
}

std::string_view to_string(AdaptationMethod m) noexcept {
  switch (m) {
    case AdaptationMethod::none: return "none";
    case AdaptationMethod::cmllr: return "cmllr";
    case AdaptationMethod::map: return "map";
    case AdaptationMethod::cmllr_map: return "cmllr+map";
    case AdaptationMethod::mllr: return "mllr";
    case AdaptationMethod::mllr_variances: return "mllr+var";
  }
  return "cmllr";
}

std::string adaptation_name(bool vtln, AdaptationMethod m) {
  if (!vtln) return std::string(to_string(m));
  return m == AdaptationMethod::none ? "vtln" : "vtln+" + std::string(to_string(m));
}

AdaptationMethod parse_adaptation_method(std::string_view text, std::string_view who, bool& vtln) {
  vtln = text == "vtln" || text.starts_with("vtln+");
  if (text == "vtln") return AdaptationMethod::none;
  const std::string_view rest = vtln ? text.substr(5) : text;
  for (auto m : {AdaptationMethod::cmllr, AdaptationMethod::map, AdaptationMethod::cmllr_map, AdaptationMethod::mllr,
                 AdaptationMethod::mllr_variances})
    if (rest == to_string(m)) return m;
  fail("{}: unknown adaptation method '{}' (methods: cmllr, map, cmllr+map, mllr, mllr+var, each with or without vtln+ in front, "
       "and vtln)",
       who, text);
}

void AvModel::adapt(AudioAdaptation a) {
  front_end.audio.warp = a.warp;
  adaptation = std::move(a);
}

AvModel AvModel::unadapted() const {
  AvModel m = *this;
  m.adaptation.reset();
  m.front_end.audio.warp = 1.0;
  return m;
}

const SpeakerStatistics* AvModel::statistics_of(std::string_view speaker) const {
  for (const auto& s : speakers)
    if (s.speaker == speaker) return &s;
  return nullptr;
}

namespace {
features::Normalizer average(const std::vector<SpeakerStatistics>& speakers, features::Normalizer SpeakerStatistics::*part) {
  if (speakers.empty()) fail("predict: the model has no speaker statistics");
  features::Normalizer n = speakers.front().*part;
  for (std::size_t i = 1; i < speakers.size(); ++i) n.mean += (speakers[i].*part).mean, n.scale += (speakers[i].*part).scale;
  n.mean /= double(speakers.size());
  n.scale /= double(speakers.size());
  return n;
}
}  // namespace

features::Normalizer AvModel::average_audio() const { return average(speakers, &SpeakerStatistics::audio); }
features::Normalizer AvModel::average_visual() const { return average(speakers, &SpeakerStatistics::visual); }

TargetStatistics AvModel::target_statistics(const std::vector<const UtteranceStreams*>& recordings, std::string source) const {
  if (recordings.empty()) fail("target statistics: no recordings ({})", source);
  std::vector<RowMatrix> audio, visual;
  for (const UtteranceStreams* u : recordings) {
    audio.push_back(raw_audio_vectors(u->audio, front_end.audio.context));
    visual.push_back(u->visual);
  }
  TargetStatistics t;
  t.audio = features::Normalizer::fit(audio);
  t.visual = features::Normalizer::fit(visual);
  t.source = std::move(source);
  return t;
}

TargetStatistics AvModel::known_target(std::string_view speaker) const {
  TargetStatistics t;
  if (const SpeakerStatistics* s = statistics_of(speaker)) {
    t.audio = s->audio;
    t.visual = s->visual;
    t.source = fmt::format("the model's statistics of {}", speaker);
  }
  return t;
}

const features::Normalizer* AvModel::audio_statistics(const TargetStatistics& target) const {
  return normalization == Normalization::speaker && target.audio ? &*target.audio : nullptr;
}

features::Normalizer AvModel::visual_statistics(const TargetStatistics& target) const {
  return target.visual ? *target.visual : average_visual();
}

std::string AvModel::describe(const TargetStatistics& target, std::string_view unknown_audio) const {
  if (normalization == Normalization::none) return "";
  const std::string audio = audio_statistics(target) ? "audio from " + target.source : std::string(unknown_audio);
  const std::string visual = target.visual ? "visual from " + target.source
                                           : fmt::format("visual from the training speakers' average ({} {})", speakers.size(), speakers.size() == 1 ? "speaker" : "speakers");
  return audio + "; " + visual;
}

RowMatrix AvModel::audio_vectors(const features::AudioFeatures& audio, const TargetStatistics& target) const {
  RowMatrix raw = raw_audio_vectors(audio, front_end.audio.context);
  if (normalization != Normalization::none) {
    const features::Normalizer* known = audio_statistics(target);
    raw = known ? known->apply(raw) : features::Normalizer::fit({raw}).apply(raw);
  }
  return project_audio(raw);
}

RowMatrix AvModel::raw_audio_vectors(const features::AudioFeatures& audio, int context_offset) const {
  return raw_audio(audio, features, context, context_offset);
}

RowMatrix AvModel::project_audio(ConstRowMatrixRef raw) const {
  RowMatrix x = audio_normalizer.apply(lda ? lda->apply(raw) : RowMatrix(raw));
  return adaptation ? adaptation->transform.apply(x) : x;
}

RowMatrix AvModel::visual_components(ConstRowMatrixRef visual, const TargetStatistics& target) const {
  return pca.project(normalization == Normalization::none ? RowMatrix(visual) : visual_statistics(target).apply(visual));
}

AvModel::Prediction AvModel::predict(const features::AudioFeatures& audio, hmm::SynthesisReport* report, const TargetStatistics& target) const {
  Prediction p;
  p.components = synthesis_mapper().synthesize(audio_vectors(audio, target), report);
  p.positions = pca.back_project(p.components);
  if (normalization != Normalization::none) p.positions = visual_statistics(target).invert(p.positions);
  p.articulators = features::articulators(p.positions, articulator_definitions(layout));
  return p;
}

AvModel::Prediction AvModel::predict(const io::Audio& audio, std::string_view where, hmm::SynthesisReport* report,
                                     const TargetStatistics& target) const {
  const features::AudioFeatures f = extract_audio_features(front_end, audio, where);
  if (auto reason = too_short(front_end, f.pp.rows())) fail("{}: {}", where, *reason);
  return predict(f, report, target);
}

AvModel train_av_model(const Dataset& train, const Corpus& corpus, const DatasetOptions& data, const AvModelOptions& o,
                       const hmm::IterationCallback& on_iteration, hmm::TrainingReport* report) {
  if (train.utterances.empty()) fail("train: no training utterances");
  check_feature_set_name(o.features, "train");
  validate(data.front_end, "train");
  validate(corpus.layout, corpus.name);
  if (o.pca_components < 1 || o.pca_components > int(corpus.layout.channels.size()))
    fail("train: {} PCA components, but the visual vector has {} channels", o.pca_components, corpus.layout.channels.size());
  AvModel m;
  m.features = o.features;
  m.context = o.context;
  m.lda_dims = o.lda_dims;
  m.lda_codewords = o.lda_codewords;
  m.pca_components = o.pca_components;
  m.front_end = data.front_end;
  m.motion_format = corpus.motion_format;
  m.layout = corpus.layout;
  m.corpus = corpus.name;
  m.trained_on = train.ids();
  m.skipped = train.skipped;
  m.normalization = o.normalization;
  std::vector<RowMatrix> visual, audio;
  for (const auto& u : train.utterances) {
    visual.push_back(u.visual);
    audio.push_back(raw_audio(u.audio, m.features, m.context, m.front_end.audio.context));
  }
  if (m.normalization != Normalization::none) {
    // Each speaker's statistics from its training frames; audio and visual standardised with them
    // (the audio with each utterance's own under utterance normalisation).
    std::map<std::string, std::vector<std::size_t>> by_speaker;
    std::vector<std::string> order;
    for (std::size_t i = 0; i < train.utterances.size(); ++i) {
      auto [it, fresh] = by_speaker.try_emplace(train.utterances[i].speaker);
      if (fresh) order.push_back(train.utterances[i].speaker);
      it->second.push_back(i);
    }
    for (const auto& name : order) {
      std::vector<RowMatrix> a, v;
      SpeakerStatistics s;
      s.speaker = name;
      for (std::size_t i : by_speaker[name]) a.push_back(audio[i]), v.push_back(visual[i]), s.frames += long(visual[i].rows());
      s.audio = features::Normalizer::fit(a);
      s.visual = features::Normalizer::fit(v);
      for (std::size_t i : by_speaker[name]) {
        audio[i] = (m.normalization == Normalization::utterance ? features::Normalizer::fit({audio[i]}) : s.audio).apply(audio[i]);
        visual[i] = s.visual.apply(visual[i]);
      }
      m.speakers.push_back(std::move(s));
    }
  }
  // Visual PCA, fitted on the training visual vectors.
  m.pca = features::PrincipalComponents::fit(visual, o.pca_components);
  std::vector<RowMatrix> components;
  for (const auto& v : visual) components.push_back(m.pca.project(v));
  // Audio: feature set, LDA (classes from k-means of the training PCA vectors), normalisation.
  if (is_lda(m.features)) {
    const hmm::SequenceSet a = hmm::SequenceSet::concatenate(audio, "train");
    const hmm::SequenceSet v = hmm::SequenceSet::concatenate(components, "train");
    m.lda = features::LinearDiscriminant::fit_to_visual(a.frames(), v.frames(), o.lda_dims, o.lda_codewords,
                                                        o.mapper.initialization.seed);
    for (auto& x : audio) x = m.lda->apply(x);
  }
  m.audio_normalizer = features::Normalizer::fit(audio);
  for (auto& x : audio) x = m.audio_normalizer.apply(x);
  const hmm::SequenceSet visual_set = hmm::SequenceSet::concatenate(components, "train");
  const auto train_mapper = [&](const hmm::SequenceSet& audio_set) {
    if (o.mapper.method == hmm::MappingMethod::rhmm && o.visual_model) {
      hmm::TrainingReport local;
      return hmm::train_mapper(audio_set, visual_set, o.mapper, o.visual_model(visual_set, o.mapper, report ? report : &local));
    }
    return hmm::train_mapper(audio_set, visual_set, o.mapper, on_iteration, report);
  };
  std::vector<std::string> speakers;
  for (const auto& u : train.utterances) speakers.push_back(u.speaker);
  check_sat(o.sat, speakers);
  m.mapper = train_mapper(hmm::SequenceSet::concatenate(audio, "train"));
  if (o.sat.rounds > 0) {
    const Retrain retrain = [&](const hmm::CrossModalHmm& current, const hmm::SequenceSet& audio_set) {
      return hmm::retrain_mapper(current, audio_set, visual_set, o.mapper, on_iteration, report);
    };
    m.mapper = speaker_adaptive_training(std::move(m.mapper), audio, speakers, o.sat, o.mapper.training.threads, retrain,
                                         &m.sat_speakers);
    m.sat = o.sat;
  }
  return m;
}

void check_compatible(const AvModel& model, const Corpus& corpus, std::string_view who) {
  if (model.layout.channels != corpus.layout.channels)
    fail("{}: the model's visual vector ({}) is not the corpus's ({})", who, fmt::join(model.layout.channels, ", "),
         fmt::join(corpus.layout.channels, ", "));
}

Recording file_recording(std::string id, const std::string& path) {
  return {std::move(id), path, [path] { return io::read_audio(path); }};
}

Recording utterance_recording(const Corpus& corpus, const Utterance& u) {
  return {u.id, u.audio.empty() ? u.motion.string() : u.audio.string(), [&corpus, u] { return read_utterance_audio(corpus, u); }};
}

std::vector<SynthesisResult> synthesize_recordings(const AvModel& model, const std::vector<Recording>& recordings, bool mean_filter,
                                                   int threads, const TargetStatistics& target, Processes* processes) {
  std::vector<SynthesisResult> out(recordings.size());
  const auto compute = [&](std::size_t first, std::size_t last) {
    tbb::task_arena(hmm::worker_threads(threads, "synth")).execute([&] {
      tbb::parallel_for(first, last, [&](std::size_t i) {
        const Recording& r = recordings[i];
        SynthesisResult& s = out[i];
        try {
          const io::Audio audio = r.read();
          s.warning = low_rate_warning(model.front_end, audio.sample_rate, r.source);
          AvModel::Prediction p = model.predict(audio, r.source, &s.report, target);
          if (mean_filter)
            for (RowMatrix* m : {&p.components, &p.positions, &p.articulators}) *m = features::mean_filter3(*m);
          s.prediction = std::move(p);
        } catch (const Error& e) {
          s.error = e.what();
        }
      });
    });
  };
  const auto pack = [&](std::size_t first, std::size_t last) {
    std::string bytes;
    for (std::size_t i = first; i < last; ++i) {
      const SynthesisResult& s = out[i];
      detail::put_string(bytes, s.warning), detail::put_string(bytes, s.error);
      const char ok = s.prediction.has_value();
      detail::put(bytes, &ok, 1);
      if (ok) put_prediction(bytes, s.prediction->components, s.prediction->positions, s.prediction->articulators), put_report(bytes, s.report);
    }
    return bytes;
  };
  const auto unpack = [&](std::size_t first, std::size_t last, const std::string& bytes) {
    detail::ByteReader in{bytes, "synth exchange"};
    for (std::size_t i = first; i < last; ++i) {
      SynthesisResult& s = out[i];
      s.warning = in.string(), s.error = in.string();
      char ok = 0;
      in.get(&ok, 1);
      if (ok) s.prediction = get_prediction(in), s.report = get_report(in);
    }
  };
  for (std::size_t i = 0; i < recordings.size(); ++i) out[i].id = recordings[i].id, out[i].source = recordings[i].source;
  // Recordings are not read before they are shared out: one each.
  share_items(processes, std::vector<double>(recordings.size(), 1.0), compute, pack, unpack);
  return out;
}

AvEvaluation evaluate_av_model(const AvModel& model, const Dataset& data, bool mean_filter, int threads, const UtterancePredictor& predict,
                               const TargetMap& targets, Processes* processes) {
  const auto& utterances = data.utterances;
  if (utterances.empty()) fail("eval: no utterances");
  const auto definitions = articulator_definitions(model.layout);
  AvEvaluation e;
  const std::size_t n = utterances.size();
  std::vector<RowMatrix> predicted[3], truth[3];  // articulators, positions, components
  for (int g = 0; g < 3; ++g) predicted[g].resize(n), truth[g].resize(n);
  e.reports.resize(n);
  const TargetStatistics unknown;
  const auto target_of = [&](const UtteranceStreams& u) -> const TargetStatistics& {
    const auto target = targets.find(u.speaker);
    return target == targets.end() ? unknown : target->second;
  };
  // The predictions, shared out over the ranks by frames (each utterance's is the same on any rank), then known to all.
  const auto compute = [&](std::size_t first, std::size_t last) {
    tbb::task_arena(hmm::worker_threads(threads, "eval")).execute([&] {
      tbb::parallel_for(first, last, [&](std::size_t i) {
        const auto& u = utterances[i];
        if (u.visual.cols() != Eigen::Index(model.layout.channels.size()))
          fail("eval: {} has {} visual channels, the model {}", u.id, u.visual.cols(), model.layout.channels.size());
        AvModel::Prediction p = predict ? predict(i, &e.reports[i]) : model.predict(u.audio, &e.reports[i], target_of(u));
        if (p.components.rows() != u.visual.rows())
          fail("eval: {}: {} frames predicted, {} measured", u.id, p.components.rows(), u.visual.rows());
        predicted[0][i] = std::move(p.articulators);
        predicted[1][i] = std::move(p.positions);
        predicted[2][i] = std::move(p.components);
      });
    });
  };
  const auto pack = [&](std::size_t first, std::size_t last) {
    std::string bytes;
    for (std::size_t i = first; i < last; ++i) {
      put_prediction(bytes, predicted[2][i], predicted[1][i], predicted[0][i]);
      put_report(bytes, e.reports[i]);
    }
    return bytes;
  };
  const auto unpack = [&](std::size_t first, std::size_t last, const std::string& bytes) {
    detail::ByteReader in{bytes, "eval exchange"};
    for (std::size_t i = first; i < last; ++i) {
      AvModel::Prediction p = get_prediction(in);
      predicted[0][i] = std::move(p.articulators), predicted[1][i] = std::move(p.positions), predicted[2][i] = std::move(p.components);
      e.reports[i] = get_report(in);
    }
  };
  std::vector<double> frames(n);
  for (std::size_t i = 0; i < n; ++i) frames[i] = double(utterances[i].visual.rows()) + 1.0;
  share_items(processes, frames, compute, pack, unpack);
  tbb::task_arena(hmm::worker_threads(threads, "eval")).execute([&] {
    tbb::parallel_for(std::size_t(0), n, [&](std::size_t i) {
      const auto& u = utterances[i];
      truth[0][i] = features::articulators(u.visual, definitions);
      truth[1][i] = u.visual;
      truth[2][i] = model.visual_components(u.visual, target_of(u));
    });
  });
  e.ids = data.ids();
  e.roughness.resize(Eigen::Index(definitions.size()));
  for (Eigen::Index a = 0; a < e.roughness.size(); ++a) {
    std::vector<RowMatrix> p(n), t(n);
    for (std::size_t i = 0; i < n; ++i) p[i] = predicted[0][i].col(a), t[i] = truth[0][i].col(a);
    const double measured = features::roughness(t);
    e.roughness(a) = measured > 0.0 ? features::roughness(p) / measured : std::numeric_limits<double>::quiet_NaN();
  }
  e.articulators = features::evaluate(predicted[0], truth[0], mean_filter);
  e.positions = features::evaluate(predicted[1], truth[1], mean_filter);
  e.components = features::evaluate(predicted[2], truth[2], mean_filter);
  e.skipped = data.skipped;
  return e;
}

TargetMap evaluation_targets(const AvModel& model, const std::vector<std::string>& speakers, const Dataset* recordings,
                             std::string_view what) {
  TargetMap targets;
  if (model.normalization == Normalization::none) return targets;
  for (const auto& speaker : speakers) {
    std::vector<const UtteranceStreams*> own;
    if (recordings)
      for (const auto& r : recordings->utterances)
        if (r.speaker == speaker) own.push_back(&r);
    targets[speaker] = own.empty() ? model.known_target(speaker)
                                   : model.target_statistics(own, fmt::format("{}'s {} ({} {})", speaker, what, own.size(), own.size() == 1 ? "utterance" : "utterances"));
  }
  return targets;
}

}  // namespace avmap::pipeline
