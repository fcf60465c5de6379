// The adaptation options shared by `adapt` and `eval --adapt-split`
// (pipeline/adaptation.hpp), under the same names in both.
#pragma once

#include "avmap/pipeline/adaptation.hpp"

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <string>

namespace avmap::apps {

struct AdaptationFlags {
  std::string method = "cmllr";
  std::string form = "diagonal";
  pipeline::AdaptationOptions options;

  pipeline::AdaptationOptions resolve(std::string_view who) const {
    pipeline::AdaptationOptions o = options;
    o.method = pipeline::parse_adaptation_method(method, std::string(who) + " --adapt-method");
    o.form = hmm::parse_transform_form(form, std::string(who) + " --adapt-form");
    pipeline::validate(o, who);
    return o;
  }
};

inline void add_adaptation_options(CLI::App* c, AdaptationFlags& f) {
  c->add_option("--adapt-method", f.method,
                "cmllr (a transform of the audio input) | map (MAP of the audio means) | cmllr+map (the transform, then MAP) | "
                "mllr (one affine transform of the audio means)");
  c->add_option("--adapt-form", f.form,
                "CMLLR transform: full | block (by feature stream: COMB's five; any other set is one) | diagonal | bias");
  c->add_option("--adapt-prior", f.options.prior_weight, "MAP's prior weight τ (frames): larger keeps the trained means")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--adapt-seconds", f.options.seconds, "Adapt on at most this much of the audio, in order (0: all of it)")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--adapt-iterations", f.options.max_iterations, "EM iteration cap (CMLLR, MAP, MLLR)")->check(CLI::PositiveNumber);
  c->add_option("--adapt-tol", f.options.tolerance, "Relative log-likelihood increase that counts as converged")->check(CLI::NonNegativeNumber);
}

// An adaptation in words: "CMLLR (full)", "MAP (τ = 10)", "CMLLR (full) + MAP (τ = 10)".
inline std::string describe(const pipeline::AudioAdaptation& a) {
  const std::string cmllr = fmt::format("CMLLR ({})", hmm::to_string(a.form)), map = fmt::format("MAP (τ = {:g})", a.prior_weight);
  switch (a.method) {
    case pipeline::AdaptationMethod::cmllr: return cmllr;
    case pipeline::AdaptationMethod::map: return map;
    case pipeline::AdaptationMethod::cmllr_map: return cmllr + " + " + map;
    case pipeline::AdaptationMethod::mllr: return "MLLR (means, one global transform)";
  }
  return cmllr;
}

// The adaptation as JSON (adapt's and eval's output).
inline nlohmann::json adaptation_json(const pipeline::AudioAdaptation& a, double frame_rate) {
  return {{"method", pipeline::to_string(a.method)}, {"form", hmm::to_string(a.form)}, {"prior_weight", a.prior_weight},
          {"source", a.source}, {"frames", a.frames}, {"seconds", double(a.frames) / frame_rate}, {"iterations", a.iterations},
          {"converged", a.converged}, {"decreases", a.decreases},
          {"log_likelihood_per_frame", {{"before", a.log_likelihood_before}, {"after", a.log_likelihood_after}}}};
}

// Audio files an adaptation is estimated on, in words: "a.wav", or "a.wav … (3 audio files)".
inline std::string audio_files_in_words(const std::vector<std::string>& files) {
  return files.size() == 1 ? files.front() : fmt::format("{} … ({} audio files)", files.front(), files.size());
}

}  // namespace avmap::apps
