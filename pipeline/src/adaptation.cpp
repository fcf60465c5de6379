// Adaptation of a bundle to a new voice (adaptation.hpp).
#include "avmap/pipeline/adaptation.hpp"

#include "avmap/hmm/map_adaptation.hpp"
#include "avmap/hmm/mllr.hpp"
#include "avmap/kernels/error.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <optional>

namespace avmap::pipeline {

void validate(const AdaptationOptions& o, std::string_view who) {
  if (!std::isfinite(o.seconds) || o.seconds < 0.0) fail("{}: the adaptation's seconds must be ≥ 0 (0: all), got {}", who, o.seconds);
  hmm::CmllrOptions c;
  c.max_iterations = o.max_iterations;
  c.tolerance = o.tolerance;
  hmm::validate(c, 1, who);
  hmm::MapOptions m;
  m.prior_weight = o.prior_weight;
  m.max_iterations = o.max_iterations;
  m.tolerance = o.tolerance;
  hmm::validate(m, who);
  hmm::MllrOptions l;
  l.max_iterations = o.max_iterations;
  l.tolerance = o.tolerance;
  hmm::validate(l, who);
}

std::vector<int> audio_streams(const AvModel& m) {
  if (m.features != "comb") return {m.mapper.audio_dim};
  std::vector<int> streams;
  for (const char* set : {"pp", "lpc", "lsf", "mfcc", "pcbf"}) streams.push_back(feature_dims(m.front_end, set, m.context, m.lda_dims));
  return streams;
}

AudioAdaptation estimate_adaptation(const AvModel& model, const std::vector<const features::AudioFeatures*>& audio,
                                    const AdaptationOptions& options, std::string source, const TargetStatistics& target) {
  validate(options, "adapt");
  if (audio.empty()) fail("adapt: no audio to adapt on");
  AvModel plain = model;
  plain.adaptation.reset();
  const long wanted = options.seconds > 0.0 ? long(std::ceil(options.seconds * model.front_end.audio.framing.frame_rate)) : 0;
  std::vector<RowMatrix> vectors;
  long frames = 0;
  for (const auto* a : audio) {
    RowMatrix x = plain.audio_vectors(*a, target);
    if (wanted > 0 && frames + x.rows() > wanted) x = RowMatrix(x.topRows(wanted - frames));
    frames += x.rows();
    if (x.rows() > 0) vectors.push_back(std::move(x));
    if (wanted > 0 && frames >= wanted) break;
  }
  const hmm::SequenceSet data = hmm::SequenceSet::concatenate(vectors, "adapt");
  const hmm::GmmHmm& audio_model = model.mapper.audio;
  AudioAdaptation a;
  a.method = options.method;
  a.form = options.form;
  a.transform = hmm::FeatureTransform::identity(model.mapper.audio_dim);
  a.source = std::move(source);
  a.frames = frames;
  a.converged = true;
  const double n = double(frames);
  // Per frame, unadapted: the first E-step's L (CMLLR's at the identity, or MAP's objective at the trained
  // means, where the prior term is 0); adapted: CMLLR's last, or with adapted means, a scoring pass.
  std::optional<double> before, after;
  if (options.method == AdaptationMethod::mllr) {
    hmm::MllrOptions l;
    l.max_iterations = options.max_iterations;
    l.tolerance = options.tolerance;
    l.threads = options.threads;
    const hmm::MllrResult r = hmm::mllr_means(audio_model, data, l);
    a.mean_transform = r.transform;
    a.audio_means = r.means;
    a.mapper = hmm::with_audio_means(model.mapper, r.means);
    a.iterations = r.iterations;
    a.converged = r.converged;
    a.decreases = r.decreases;
    a.log_likelihood_before = r.log_likelihoods.front() / n;
    a.log_likelihood_after = r.log_likelihoods.back() / n;
    return a;
  }
  if (options.method != AdaptationMethod::map) {
    hmm::CmllrOptions c;
    c.form = options.form;
    if (options.form == hmm::TransformForm::block) c.blocks = audio_streams(model);
    c.max_iterations = options.max_iterations;
    c.tolerance = options.tolerance;
    c.threads = options.threads;
    const hmm::CmllrResult r = hmm::estimate_cmllr(audio_model, data, c);
    before = r.log_likelihoods.front();
    after = r.log_likelihoods.back();
    a.transform = r.transform;
    a.iterations += r.iterations;
    a.converged = a.converged && r.converged;
    a.decreases += r.decreases;
  }
  if (options.method != AdaptationMethod::cmllr) {
    hmm::MapOptions m;
    m.prior_weight = options.prior_weight;
    m.max_iterations = options.max_iterations;
    m.tolerance = options.tolerance;
    m.threads = options.threads;
    const hmm::MapResult r = hmm::map_means(audio_model, a.transform.apply(data), m);
    if (!before) before = r.objectives.front();
    a.prior_weight = options.prior_weight;
    a.audio_means = r.means;
    a.mapper = hmm::with_audio_means(model.mapper, r.means);
    a.iterations += r.iterations;
    a.converged = a.converged && r.converged;
    a.decreases += r.decreases;
    after = hmm::adapted_log_likelihood(a.mapper.audio, data, a.transform, options.threads);
  }
  a.log_likelihood_before = *before / n;
  a.log_likelihood_after = *after / n;
  return a;
}

std::vector<features::AudioFeatures> adaptation_audio(const AvModel& model, const std::vector<Recording>& recordings, double seconds,
                                                      std::vector<std::string>* warnings) {
  std::vector<features::AudioFeatures> out;
  const double rate = model.front_end.audio.framing.frame_rate;
  double have = 0.0;
  for (const Recording& r : recordings) {
    const io::Audio audio = r.read();
    if (warnings) {
      std::string w = low_rate_warning(model.front_end, audio.sample_rate, r.source);
      if (!w.empty()) warnings->push_back(std::move(w));
    }
    features::AudioFeatures f = extract_audio_features(model.front_end, audio, r.source);
    if (auto reason = too_short(model.front_end, f.pp.rows())) fail("{}: {}", r.source, *reason);
    have += double(f.pp.rows()) / rate;
    out.push_back(std::move(f));
    if (seconds > 0.0 && have >= seconds) break;
  }
  return out;
}

AudioAdaptation adapt_to_recordings(const AvModel& model, const std::vector<Recording>& recordings, const AdaptationOptions& options,
                                    std::string_view what, const TargetStatistics& target, std::vector<std::string>* warnings) {
  validate(options, "adapt");
  const std::vector<features::AudioFeatures> audio = adaptation_audio(model, recordings, options.seconds, warnings);
  std::vector<const features::AudioFeatures*> parts;
  long frames = 0;
  for (const auto& a : audio) parts.push_back(&a), frames += long(a.pp.rows());
  const double read = double(frames) / model.front_end.audio.framing.frame_rate;
  const double seconds = options.seconds > 0.0 ? std::min(options.seconds, read) : read;
  const std::string source =
      fmt::format("{}, {} {}, {:.1f} s", what, audio.size(), audio.size() == 1 ? "recording" : "recordings", seconds);
  return estimate_adaptation(model, parts, options, source, target);
}

}  // namespace avmap::pipeline
