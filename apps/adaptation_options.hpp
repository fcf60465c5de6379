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
  std::vector<double> warps = {0.80, 1.20, 0.02};
  pipeline::AdaptationOptions options;

  pipeline::AdaptationOptions resolve(std::string_view who) const {
    pipeline::AdaptationOptions o = options;
    o.method = pipeline::parse_adaptation_method(method, std::string(who) + " --adapt-method", o.vtln);
    if (warps.size() != 3) fail("{} --adapt-warps: give LOW,HIGH,STEP (three numbers), got {}", who, warps.size());
    o.warp_low = warps[0], o.warp_high = warps[1], o.warp_step = warps[2];
    o.form = hmm::parse_transform_form(form, std::string(who) + " --adapt-form");
    pipeline::validate(o, who);
    return o;
  }
};

inline void add_adaptation_options(CLI::App* c, AdaptationFlags& f) {
  c->add_option("--adapt-method", f.method,
                "cmllr (a transform of the audio input) | map (MAP of the audio means) | cmllr+map (the transform, then MAP) | "
                "mllr (one affine transform of the audio means) | mllr+var (that, then one transform of the audio covariances) | vtln (the front end's warp factor, by likelihood on a grid), "
                "alone or in front of another: vtln+cmllr, …");
  c->add_option("--adapt-classes", f.options.classes,
                "CMLLR's regression classes: the audio components clustered by their means, a transform each (default 1)")
      ->check(CLI::Range(1, 4096));
  c->add_option("--adapt-class-frames", f.options.class_frames,
                "Occupancy a class needs for its own transform (0: 4× a transform's free parameters); below it, the global one")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--adapt-warps", f.warps, "VTLN's grid of warp factors: LOW,HIGH,STEP")->delimiter(',')->expected(3);
  c->add_option("--adapt-form", f.form,
                "CMLLR transform: full | block (by feature stream: COMB's five; any other set is one) | diagonal | bias");
  c->add_option("--adapt-prior", f.options.prior_weight, "MAP's prior weight τ (frames): larger keeps the trained means")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--adapt-seconds", f.options.seconds, "Adapt on at most this much of the audio, in order (0: all of it)")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--adapt-iterations", f.options.max_iterations, "EM iteration cap (CMLLR, MAP, MLLR)")->check(CLI::PositiveNumber);
  c->add_option("--adapt-tol", f.options.tolerance, "Relative log-likelihood increase that counts as converged")->check(CLI::NonNegativeNumber);
}

// An adaptation in words: "CMLLR (full)", "MAP (τ = 10)", "CMLLR (full) + MAP (τ = 10)", "VTLN (α = 0.92) + CMLLR (full)".
inline std::string describe(const pipeline::AudioAdaptation& a) {
  const std::string cmllr = a.class_transforms.empty() ? fmt::format("CMLLR ({})", hmm::to_string(a.form))
                                                      : fmt::format("CMLLR ({}, {} regression classes)", hmm::to_string(a.form),
                                                                    a.class_transforms.size()),
                    map = fmt::format("MAP (τ = {:g})", a.prior_weight);
  const std::string vtln = fmt::format("VTLN (α = {:g})", a.warp);
  std::string method;
  switch (a.method) {
    case pipeline::AdaptationMethod::none: return vtln;
    case pipeline::AdaptationMethod::cmllr: method = cmllr; break;
    case pipeline::AdaptationMethod::map: method = map; break;
    case pipeline::AdaptationMethod::cmllr_map: method = cmllr + " + " + map; break;
    case pipeline::AdaptationMethod::mllr: method = "MLLR (means, one global transform)"; break;
    case pipeline::AdaptationMethod::mllr_variances: method = "MLLR (means and variances, one global transform each)"; break;
  }
  return a.vtln ? vtln + " + " + method : method;
}

// The adaptation as JSON (adapt's and eval's output).
inline nlohmann::json adaptation_json(const pipeline::AudioAdaptation& a, double frame_rate) {
  nlohmann::json j = {{"method", pipeline::adaptation_name(a.vtln, a.method)}, {"form", hmm::to_string(a.form)},
                      {"prior_weight", a.prior_weight}, {"source", a.source}, {"frames", a.frames},
                      {"seconds", double(a.frames) / frame_rate}, {"iterations", a.iterations}, {"converged", a.converged},
                      {"decreases", a.decreases},
                      {"log_likelihood_per_frame", {{"before", a.log_likelihood_before}, {"after", a.log_likelihood_after}}}};
  if (!a.class_transforms.empty()) j["classes"] = a.class_transforms.size();
  if (a.vtln) {
    j["warp"] = a.warp;
    nlohmann::json grid = nlohmann::json::array();
    for (std::size_t i = 0; i < a.warps.size(); ++i) grid.push_back({{"warp", a.warps[i]}, {"log_likelihood_per_frame", a.warp_log_likelihoods[i]}});
    j["warp_grid"] = grid;
  }
  return j;
}

// Audio files an adaptation is estimated on, in words: "a.wav", or "a.wav … (3 audio files)".
inline std::string audio_files_in_words(const std::vector<std::string>& files) {
  return files.size() == 1 ? files.front() : fmt::format("{} … ({} audio files)", files.front(), files.size());
}

}  // namespace avmap::apps
