// The adaptation options shared by `adapt` and `eval --adapt-split`
// (pipeline/adaptation.hpp), under the same names in both.
#pragma once

#include "avmap/pipeline/adaptation.hpp"

#include <CLI/CLI.hpp>

#include <string>

namespace avmap::apps {

struct AdaptationFlags {
  std::string form = "full";
  pipeline::AdaptationOptions options;

  pipeline::AdaptationOptions resolve(std::string_view who) const {
    pipeline::AdaptationOptions o = options;
    o.form = hmm::parse_transform_form(form, std::string(who) + " --adapt-form");
    pipeline::validate(o, who);
    return o;
  }
};

inline void add_adaptation_options(CLI::App* c, AdaptationFlags& f) {
  c->add_option("--adapt-form", f.form,
                "CMLLR transform: full | block (by feature stream: COMB's five; any other set is one) | diagonal | bias");
  c->add_option("--adapt-seconds", f.options.seconds, "Adapt on at most this much of the audio, in order (0: all of it)")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--adapt-iterations", f.options.max_iterations, "CMLLR EM iteration cap")->check(CLI::PositiveNumber);
  c->add_option("--adapt-tol", f.options.tolerance, "Relative log-likelihood increase that counts as converged")->check(CLI::NonNegativeNumber);
}

// "…, 12 utterances, 60.0 s": what an adaptation was estimated on.
inline std::string adaptation_source(std::string what, std::size_t recordings, double seconds) {
  return fmt::format("{}, {} {}, {:.1f} s", what, recordings, recordings == 1 ? "recording" : "recordings", seconds);
}

}  // namespace avmap::apps
