// A sweep's grid: configurations, their text and their expansion (sweep_grid.hpp).
#include "avmap/pipeline/sweep_grid.hpp"

#include "avmap/kernels/error.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <set>

namespace avmap::pipeline {
namespace {

template <class T>
T parse_number(const std::string& text, std::string_view column, std::string_view who) {
  T value{};
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (error != std::errc() || end != text.data() + text.size()) fail("{}: {} '{}' is not a whole number", who, column, text);
  return value;
}

}  // namespace

std::string CovarianceSpec::to_string() const {
  const std::string type_name(hmm::to_string(type));
  return regularization == kernels::CovarianceRegularization{} ? type_name : type_name + "+" + kernels::to_string(regularization);
}

CovarianceSpec parse_covariance_spec(std::string_view text, std::string_view who) {
  CovarianceSpec c;
  const std::size_t plus = text.find('+');
  c.type = hmm::parse_covariance_type(text.substr(0, plus), who);
  if (plus != std::string_view::npos) c.regularization = kernels::parse_regularization(text.substr(plus + 1), who);
  hmm::validate(c.regularization, who);
  return c;
}

std::string SpeakerField::to_string() const {
  std::string s = train;
  if (normalization != Normalization::none) s += fmt::format(":{}", pipeline::to_string(normalization));
  if (!eval.empty() && eval != train) s += ">" + eval;
  if (!target_split.empty()) s += "@" + target_split;
  if (!adaptation.empty()) s += "~" + adaptation;
  return s;
}

SpeakerField parse_speaker_field(const std::string& field, std::string_view who) {
  SpeakerField f;
  std::size_t at = 0;
  char kind = 0;  // 0: the training selection
  while (at <= field.size()) {
    const std::size_t end = std::min(field.find_first_of(">:@~", at), field.size());
    const std::string part = field.substr(at, end - at);
    if (part.empty()) fail("{}: speaker field '{}' has an empty part", who, field);
    std::string& slot = kind == 0 ? f.train : kind == '>' ? f.eval : kind == '@' ? f.target_split : kind == '~' ? f.adaptation : f.train;
    if (kind == ':') {
      if (f.normalization != Normalization::none) fail("{}: speaker field '{}' names a normalisation twice", who, field);
      f.normalization = parse_normalization(part, who);
      if (f.normalization == Normalization::none) fail("{}: speaker field '{}': ':none' is written without the part", who, field);
    } else {
      if (kind != 0 && !slot.empty()) fail("{}: speaker field '{}' repeats '{}'", who, field, kind);
      slot = part;
    }
    if (end == field.size()) break;
    kind = field[end];
    at = end + 1;
  }
  if (f.eval.empty()) f.eval = f.train;
  if (!f.adaptation.empty()) {
    bool vtln = false;
    parse_adaptation_method(f.adaptation, fmt::format("{}: speaker field '{}'", who, field), vtln);  // a method adapt knows
    if (f.eval.find('+') != std::string::npos || f.eval == "all")
      fail("{}: speaker field '{}': an adaptation is to one evaluated speaker, not '{}'", who, field, f.eval);
  }
  if (!f.target_split.empty() && f.normalization == Normalization::none)
    fail("{}: speaker field '{}': @{} names target statistics, which only a normalised model uses", who, field, f.target_split);
  return f;
}

std::string SweepConfig::key() const {
  return fmt::format("{},{},{},{},{},{},{},{}", speaker, hmm::to_string(method), features, context ? 1 : 0, states, mixtures,
                     covariance.to_string(), seed);
}

std::string SweepConfig::label() const {
  return fmt::format("{} {} {} context={} N={} M={} {} seed={}", speaker, hmm::to_string(method), features, context ? "on" : "off", states,
                     mixtures, covariance.to_string(), seed);
}

std::vector<SweepConfig> SweepGrid::expand() const {
  auto need = [](bool empty, const char* axis) {
    if (empty) fail("sweep: the grid has no {}", axis);
  };
  const double size = double(speakers.size()) * double(std::max<std::size_t>(eval_speakers.size(), 1)) * double(normalizations.size()) *
                      double(methods.size()) * double(features.size()) * double(contexts.size()) * double(states.size()) *
                      double(mixtures.size()) * double(covariances.size()) * double(seeds.size());
  if (size > kMaxSweepConfigurations)
    fail("sweep: the grid has {:.0f} configurations, more than {:.0f}: split it into several sweeps (they can share one file)", size,
         kMaxSweepConfigurations);
  need(speakers.empty(), "speakers");
  need(methods.empty(), "methods");
  need(features.empty(), "feature sets");
  need(contexts.empty(), "context settings");
  need(states.empty(), "state counts");
  need(mixtures.empty(), "mixture counts");
  need(covariances.empty(), "covariance types");
  need(seeds.empty(), "seeds");
  for (const auto& s : speakers)
    if (s.empty() || s.find_first_of(",\"\n\r") != std::string::npos) fail("sweep: speaker name '{}' cannot be a CSV field", s);
  for (const auto& s : eval_speakers)
    if (s.empty() || s.find_first_of(",\"\n\r>:@~") != std::string::npos) fail("sweep: evaluation speakers '{}' cannot be a selection", s);
  if (normalizations.empty()) fail("sweep: the grid has no normalisations");
  // The speaker fields: each training selection × evaluation selection × normalisation.
  std::vector<std::string> fields;
  for (const auto& s : speakers)
    for (const auto& e : eval_speakers.empty() ? std::vector<std::string>{""} : eval_speakers)
      for (auto n : normalizations)
        for (const auto& a : adaptations.empty() ? std::vector<std::string>{""} : adaptations) {
          SpeakerField f = parse_speaker_field(s, "sweep");
          if (!e.empty()) f.eval = e;
          if (n != Normalization::none) f.normalization = n;
          if (f.normalization != Normalization::none && f.target_split.empty()) f.target_split = target_split;
          if (!a.empty() && a != "none") f.adaptation = a;
          const std::string text = parse_speaker_field(f.to_string(), "sweep").to_string();  // checked as a field
          if (std::find(fields.begin(), fields.end(), text) == fields.end()) fields.push_back(text);
        }
  for (const auto& f : features) check_feature_set_name(f, "sweep");
  for (int n : states)
    if (n < 1) fail("sweep: N must be at least 1, got {}", n);
  for (int m : mixtures)
    if (m < 1) fail("sweep: M must be at least 1, got {}", m);
  std::vector<SweepConfig> out;
  std::set<std::string> seen;
  for (const auto& speaker : fields)
    for (const auto& f : features)
      for (bool context : contexts)
        for (auto cov : covariances)
          for (int m : mixtures)
            for (int n : states)
              for (auto seed : seeds)
                for (auto method : methods) {
                  SweepConfig c{speaker, method, f, context, n, m, cov, seed};
                  if (seen.insert(c.key()).second) out.push_back(c);
                }
  return out;
}

SweepConfig SweepConfig::parse(const std::vector<std::string>& columns, std::string_view who) {
  if (columns.size() < 8) fail("{}: {} configuration columns, expected 8 ({})", who, columns.size(), kSweepConfigColumns);
  SweepConfig c;
  c.speaker = parse_speaker_field(columns[0], who).to_string();
  c.method = hmm::parse_mapping_method(columns[1], who);
  check_feature_set_name(columns[2], who);
  c.features = columns[2];
  if (columns[3] != "0" && columns[3] != "1") fail("{}: context '{}' is not 0 or 1", who, columns[3]);
  c.context = columns[3] == "1";
  c.states = parse_number<int>(columns[4], "states", who);
  c.mixtures = parse_number<int>(columns[5], "mixtures", who);
  c.covariance = parse_covariance_spec(columns[6], who);
  c.seed = parse_number<std::uint64_t>(columns[7], "seed", who);
  return c;
}

AvModelOptions options_for(const SweepConfig& config, const AvModelOptions& base) {
  const SpeakerField trained = parse_speaker_field(config.speaker, "sweep").trained();
  AvModelOptions o = base;
  o.normalization = trained.normalization;
  o.features = config.features;
  o.context = config.context;
  o.mapper.method = config.method;
  o.mapper.states = config.states;
  o.mapper.mixtures = config.mixtures;
  o.mapper.covariance = config.covariance.type;
  o.mapper.training.regularization = o.mapper.initialization.regularization = config.covariance.regularization;
  o.mapper.initialization.seed = config.seed;
  return o;
}

}  // namespace avmap::pipeline
