// --cov-reg, --cov-floor and --shrinkage: how training regularises the covariances (SPEC §1.6).
#pragma once

#include "avmap/hmm/baum_welch.hpp"
#include "avmap/kernels/regularize.hpp"

#include <CLI/CLI.hpp>

#include <string>
#include <string_view>

namespace avmap::apps {

struct RegularizationOptions {
  std::string method = "vfloor";
  double floor = 1e-3;
  double shrinkage = 0.0;

  kernels::CovarianceRegularization resolve(std::string_view who) const {
    kernels::CovarianceRegularization r;
    r.method = kernels::parse_regularization_method(method, who);
    r.relative_floor = floor;
    r.shrinkage_frames = shrinkage;
    if (r.method == kernels::RegularizationMethod::shrink && !(shrinkage > 0.0))
      fail("{}: --cov-reg shrink needs --shrinkage TAU > 0 (pseudo-frames of the diagonal prior)", who);
    if (r.method != kernels::RegularizationMethod::shrink && shrinkage != 0.0)
      fail("{}: --shrinkage is for --cov-reg shrink", who);
    hmm::validate(r, who);
    return r;
  }
};

// The same names in hmm fit, train and (as a grid axis) sweep; --variance-floor is the older name of
// --cov-floor, still accepted.
inline void add_regularization_options(CLI::App* c, RegularizationOptions& o) {
  c->add_option("--cov-reg", o.method, "Covariance regularisation: vfloor (HTK), additive, eigen or shrink")->capture_default_str();
  c->add_option("--cov-floor,--variance-floor", o.floor, "Its floor f, a fraction of the global variance")->capture_default_str();
  c->add_option("--shrinkage", o.shrinkage, "shrink: pseudo-frames tau of the diagonal prior, rho = tau / (n + tau)");
}

}  // namespace avmap::apps
