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
  if (o.method == AdaptationMethod::none && !o.vtln) fail("{}: adaptation method 'none' is VTLN alone: give vtln", who);
  if (o.classes < 1 || o.classes > 4096) fail("{}: CMLLR's regression classes must be 1…4096, got {}", who, o.classes);
  if (o.classes > 1 && o.method != AdaptationMethod::cmllr)
    fail("{}: regression classes are CMLLR's (the cmllr or vtln+cmllr method), not {}'s", who, to_string(o.method));
  if (!(o.class_frames >= 0.0) || !std::isfinite(o.class_frames)) fail("{}: a class's frames must be ≥ 0, got {}", who, o.class_frames);
  if (o.vtln) features::warp_grid(o.warp_low, o.warp_high, o.warp_step, who);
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

namespace {

// The mapper's audio input of the recordings, cut to the options' seconds; frames: how many.
hmm::SequenceSet adaptation_data(const AvModel& plain, const std::vector<const features::AudioFeatures*>& audio, double seconds,
                                 const TargetStatistics& target, long& frames) {
  const long wanted = seconds > 0.0 ? long(std::ceil(seconds * plain.front_end.audio.framing.frame_rate)) : 0;
  std::vector<RowMatrix> vectors;
  frames = 0;
  for (const auto* a : audio) {
    RowMatrix x = plain.audio_vectors(*a, target);
    if (wanted > 0 && frames + x.rows() > wanted) x = RowMatrix(x.topRows(wanted - frames));
    frames += x.rows();
    if (x.rows() > 0) vectors.push_back(std::move(x));
    if (wanted > 0 && frames >= wanted) break;
  }
  return hmm::SequenceSet::concatenate(vectors, "adapt");
}

// options.method (none included) on the unadapted model's input `data`.
AudioAdaptation estimate_on(const AvModel& plain, const hmm::SequenceSet& data, long frames, const AdaptationOptions& options,
                            std::string source) {
  const hmm::GmmHmm& audio_model = plain.mapper.audio;
  AudioAdaptation a;
  a.method = options.method;
  a.form = options.form;
  a.transform = hmm::FeatureTransform::identity(plain.mapper.audio_dim);
  a.source = std::move(source);
  a.frames = frames;
  a.converged = true;
  const double n = double(frames);
  if (options.method == AdaptationMethod::none) {
    a.log_likelihood_before = a.log_likelihood_after = hmm::adapted_log_likelihood(audio_model, data, a.transform, options.threads) / n;
    return a;
  }
  // Per frame, unadapted: the first E-step's L (CMLLR's at the identity, or MAP's objective at the trained
  // means, where the prior term is 0); adapted: CMLLR's last, or with adapted means, a scoring pass.
  std::optional<double> before, after;
  if (options.method == AdaptationMethod::mllr || options.method == AdaptationMethod::mllr_variances) {
    hmm::MllrOptions l;
    l.max_iterations = options.max_iterations;
    l.tolerance = options.tolerance;
    l.threads = options.threads;
    const hmm::MllrResult r = hmm::mllr_means(audio_model, data, l);
    a.mean_transform = r.transform;
    a.audio_means = r.means;
    a.mapper = hmm::with_audio_means(plain.mapper, r.means);
    a.iterations = r.iterations;
    a.converged = r.converged;
    a.decreases = r.decreases;
    a.log_likelihood_before = r.log_likelihoods.front() / n;
    a.log_likelihood_after = r.log_likelihoods.back() / n;
    if (options.method == AdaptationMethod::mllr_variances) {
      // The variances after the means, with the adapted means fixed.
      const hmm::MllrVarianceResult v = hmm::mllr_variances(a.mapper.audio, data, l);
      a.variance_transform = v.transform;
      a.mapper = hmm::with_audio_variance_transform(a.mapper, v.transform);
      a.iterations += v.iterations;
      a.converged = a.converged && v.converged;
      a.decreases += v.decreases;
      a.log_likelihood_after = v.log_likelihoods.back() / n;
    }
    return a;
  }
  if (options.method != AdaptationMethod::map) {
    hmm::CmllrOptions c;
    c.form = options.form;
    if (options.form == hmm::TransformForm::block) c.blocks = audio_streams(plain);
    c.max_iterations = options.max_iterations;
    c.tolerance = options.tolerance;
    c.threads = options.threads;
    if (options.classes > 1) {
      // Regression classes: the global transform, then one per class of components, in model space.
      const double needed = options.class_frames > 0.0 ? options.class_frames
                                                        : 4.0 * double(hmm::free_parameters(c.form, plain.mapper.audio_dim, c.blocks));
      const hmm::CmllrClassResult r =
          hmm::estimate_cmllr_classes(audio_model, data, hmm::regression_classes(audio_model, options.classes), c, needed);
      a.class_transforms = r.transforms;
      a.component_classes = r.classes;
      a.mapper = hmm::with_class_transforms(plain.mapper, r.transforms, r.classes);
      a.iterations = r.global.iterations + r.iterations;
      a.converged = r.global.converged && r.converged;
      a.decreases = r.global.decreases + r.decreases;
      a.log_likelihood_before = r.global.log_likelihoods.front() / n;
      a.log_likelihood_after = r.log_likelihoods.back() / n;
      return a;
    }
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
    a.mapper = hmm::with_audio_means(plain.mapper, r.means);
    a.iterations += r.iterations;
    a.converged = a.converged && r.converged;
    a.decreases += r.decreases;
    after = hmm::adapted_log_likelihood(a.mapper.audio, data, a.transform, options.threads);
  }
  a.log_likelihood_before = *before / n;
  a.log_likelihood_after = *after / n;
  return a;
}

}  // namespace

AudioAdaptation estimate_adaptation(const AvModel& model, const std::vector<const features::AudioFeatures*>& audio,
                                    const AdaptationOptions& options, std::string source, const TargetStatistics& target) {
  validate(options, "adapt");
  if (options.vtln) fail("adapt: VTLN needs the audio at every warp (features::WarpableAudioFeatures), not at one");
  if (audio.empty()) fail("adapt: no audio to adapt on");
  const AvModel plain = model.unadapted();
  long frames = 0;
  const hmm::SequenceSet data = adaptation_data(plain, audio, options.seconds, target, frames);
  return estimate_on(plain, data, frames, options, std::move(source));
}

AudioAdaptation estimate_adaptation(const AvModel& model, const std::vector<const features::WarpableAudioFeatures*>& audio,
                                    const AdaptationOptions& options, std::string source, const TargetStatistics& target) {
  validate(options, "adapt");
  if (audio.empty()) fail("adapt: no audio to adapt on");
  const AvModel plain = model.unadapted();
  const auto at = [&](double warp, std::vector<features::AudioFeatures>& kept) {
    kept.clear();
    for (const auto* a : audio) kept.push_back(a->at(warp));
    std::vector<const features::AudioFeatures*> parts;
    for (const auto& k : kept) parts.push_back(&k);
    return parts;
  };
  std::vector<features::AudioFeatures> kept;
  long frames = 0;
  if (!options.vtln) {
    const hmm::SequenceSet data = adaptation_data(plain, at(1.0, kept), options.seconds, target, frames);
    return estimate_on(plain, data, frames, options, std::move(source));
  }
  if (target.audio)
    fail("adapt: VTLN with the target's audio statistics ({}) is not supported: they are of its unwarped features", target.source);
  // VTLN: each warp's log-likelihood per frame under the unadapted audio HMM; the best (the one nearest
  // 1 among equals), and the method on the input at it.
  const hmm::FeatureTransform identity = hmm::FeatureTransform::identity(plain.mapper.audio_dim);
  const auto input = [&](double warp) { return adaptation_data(plain, at(warp, kept), options.seconds, target, frames); };
  const auto score = [&](const hmm::SequenceSet& data) {
    return hmm::adapted_log_likelihood(plain.mapper.audio, data, identity, options.threads) / double(frames);
  };
  const std::vector<double> warps = features::warp_grid(options.warp_low, options.warp_high, options.warp_step, "adapt");
  std::vector<double> scores;
  std::size_t best = 0;
  std::optional<hmm::SequenceSet> data;  // the input at the best warp so far
  for (std::size_t i = 0; i < warps.size(); ++i) {
    hmm::SequenceSet x = input(warps[i]);
    scores.push_back(score(x));
    if (i == 0 || scores[i] > scores[best] || (scores[i] == scores[best] && std::abs(warps[i] - 1.0) < std::abs(warps[best] - 1.0))) {
      best = i;
      data = std::move(x);
    }
  }
  const auto one = std::find(warps.begin(), warps.end(), 1.0);
  const double unwarped = one != warps.end() ? scores[std::size_t(one - warps.begin())] : score(input(1.0));
  AdaptationOptions rest = options;
  rest.vtln = false;
  AudioAdaptation a = estimate_on(plain, *data, frames, rest, std::move(source));
  a.vtln = true;
  a.warp = warps[best];
  a.warps = warps;
  a.warp_log_likelihoods = scores;
  a.log_likelihood_before = unwarped;
  return a;
}

std::vector<features::WarpableAudioFeatures> adaptation_audio(const AvModel& model, const std::vector<Recording>& recordings,
                                                              double seconds, std::vector<std::string>* warnings) {
  const AvModel plain = model.unadapted();
  std::vector<features::WarpableAudioFeatures> out;
  const double rate = plain.front_end.audio.framing.frame_rate;
  double have = 0.0;
  for (const Recording& r : recordings) {
    const io::Audio audio = r.read();
    if (warnings) {
      std::string w = low_rate_warning(plain.front_end, audio.sample_rate, r.source);
      if (!w.empty()) warnings->push_back(std::move(w));
    }
    features::WarpableAudioFeatures f = warpable_audio_features(plain.front_end, audio, r.source);
    if (auto reason = too_short(plain.front_end, f.frames())) fail("{}: {}", r.source, *reason);
    have += double(f.frames()) / rate;
    out.push_back(std::move(f));
    if (seconds > 0.0 && have >= seconds) break;
  }
  return out;
}

AudioAdaptation adapt_to_recordings(const AvModel& model, const std::vector<Recording>& recordings, const AdaptationOptions& options,
                                    std::string_view what, const TargetStatistics& target, std::vector<std::string>* warnings) {
  validate(options, "adapt");
  const std::vector<features::WarpableAudioFeatures> audio = adaptation_audio(model, recordings, options.seconds, warnings);
  std::vector<const features::WarpableAudioFeatures*> parts;
  long frames = 0;
  for (const auto& a : audio) parts.push_back(&a), frames += long(a.frames());
  const double read = double(frames) / model.front_end.audio.framing.frame_rate;
  const double seconds = options.seconds > 0.0 ? std::min(options.seconds, read) : read;
  const std::string source =
      fmt::format("{}, {} {}, {:.1f} s", what, audio.size(), audio.size() == 1 ? "recording" : "recordings", seconds);
  return estimate_adaptation(model, parts, options, source, target);
}

}  // namespace avmap::pipeline
