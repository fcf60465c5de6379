#include "avmap/pipeline/sweep.hpp"

#include "avmap/pipeline/distributed.hpp"

#include "avmap/io/csv.hpp"
#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/hmm/threads.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <tbb/info.h>
#include <tbb/task_group.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <deque>
#include <future>
#include <map>
#include <thread>
#include <atomic>
#include <cmath>
#include <chrono>
#include <mutex>
#include <sstream>

namespace avmap::pipeline {
namespace {

constexpr int kConfigColumns = 8;
// Columns added after the first sweep files were written, right after hmmi_iterations (column 14).
constexpr std::string_view kEventColumns = ",decreases,hmmi_cap_hits,hmmi_decreases";
constexpr int kColumnsBeforeEvents = 14;
// The last column, added later still: why the configuration failed (empty when it did not).
constexpr std::string_view kErrorColumn = ",error";

// The i-th comma of a line (0-based), or npos.
std::size_t nth_comma(const std::string& line, int i) {
  std::size_t at = std::string::npos;
  for (int k = 0; k <= i; ++k) {
    at = line.find(',', at == std::string::npos ? 0 : at + 1);
    if (at == std::string::npos) return at;
  }
  return at;
}

// Configurations that train the same model: LMS-HMM and HMMI share one, lms-mlpg and hmmi-mlpg another,
// and configurations evaluated on other speakers (or with other target statistics) share it too.
std::string training_key(SweepConfig c) {
  c.method = hmm::model_method(c.method);
  c.speaker = parse_speaker_field(c.speaker, "sweep").trained().to_string();
  return c.key();
}

std::string config_columns(const std::string& line) {
  std::size_t at = 0;
  for (int i = 0; i < kConfigColumns; ++i) {
    at = line.find(',', at);
    if (at == std::string::npos) return line;
    ++at;
  }
  return line.substr(0, at - 1);
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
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
  return s;
}

SpeakerField parse_speaker_field(const std::string& field, std::string_view who) {
  SpeakerField f;
  std::size_t at = 0;
  char kind = 0;  // 0: the training selection
  while (at <= field.size()) {
    const std::size_t end = std::min(field.find_first_of(">:@", at), field.size());
    const std::string part = field.substr(at, end - at);
    if (part.empty()) fail("{}: speaker field '{}' has an empty part", who, field);
    std::string& slot = kind == 0 ? f.train : kind == '>' ? f.eval : kind == '@' ? f.target_split : f.train;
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
    if (s.empty() || s.find_first_of(",\"\n\r>:@") != std::string::npos) fail("sweep: evaluation speakers '{}' cannot be a selection", s);
  if (normalizations.empty()) fail("sweep: the grid has no normalisations");
  // The speaker fields: each training selection × evaluation selection × normalisation.
  std::vector<std::string> fields;
  for (const auto& s : speakers)
    for (const auto& e : eval_speakers.empty() ? std::vector<std::string>{""} : eval_speakers)
      for (auto n : normalizations) {
        SpeakerField f = parse_speaker_field(s, "sweep");
        if (!e.empty()) f.eval = e;
        if (n != Normalization::none) f.normalization = n;
        if (f.normalization != Normalization::none && f.target_split.empty()) f.target_split = target_split;
        const std::string text = f.to_string();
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

std::string sweep_header(const std::vector<std::string>& eval_splits, const std::vector<std::string>& articulators) {
  std::string h = "speaker,method,features,context,states,mixtures,covariance,seed,iterations,converged,log_likelihood,"
                  "train_seconds,synth_seconds,hmmi_iterations" + std::string(kEventColumns);
  for (const auto& s : eval_splits) {
    h += fmt::format(",cc_mean_{}", s);
    for (const auto& a : articulators) h += fmt::format(",cc_{0}_{1},nmse_{0}_{1},cc_sentence_{0}_{1}", a, s);
  }
  return h + std::string(kErrorColumn);
}

double SweepRow::Scores::mean_cc() const {
  double sum = 0.0;
  for (double c : cc) sum += c;
  return cc.empty() ? 0.0 : sum / double(cc.size());
}

std::string format_sweep_row(const SweepRow& r) {
  std::string line = fmt::format("{},{},{},{:.10g},{:.4f},{:.4f},{:.3f},{},{},{}", r.config.key(), r.iterations, r.converged ? 1 : 0,
                                 r.log_likelihood, r.train_seconds, r.synth_seconds, r.hmmi_iterations, r.decreases,
                                 r.hmmi_cap_hits, r.hmmi_decreases);
  for (const auto& s : r.splits) {
    line += fmt::format(",{:.6f}", s.mean_cc());
    for (std::size_t a = 0; a < s.cc.size(); ++a) line += fmt::format(",{:.6f},{:.6f},{:.6f}", s.cc[a], s.nmse[a], s.cc_sentence[a]);
  }
  return line + ",";
}

std::string format_failed_sweep_row(const SweepConfig& config, const std::string& error, const std::string& header) {
  // The configuration, empty results, the message on one line (a CSV text field, quoted where it must be).
  std::string message = error.empty() ? "failed without a message" : error;
  for (char& c : message)
    if (c == '\n' || c == '\r') c = ' ';
  const auto columns = std::count(header.begin(), header.end(), ',') + 1;
  return config.key() + std::string(std::size_t(columns - kConfigColumns - 1), ',') + "," + io::csv_field(message);
}

bool sweep_row_failed(const std::string& line) { return !line.empty() && line.back() != ','; }

std::map<std::string, std::string> read_sweep_file(const std::filesystem::path& path, const std::string& header, bool* upgraded) {
  std::map<std::string, std::string> rows;
  if (upgraded) *upgraded = false;
  if (!std::filesystem::exists(path)) return rows;
  std::istringstream in(io::read_file(path));
  std::string line;
  if (!std::getline(in, line)) return rows;
  // Older files: without the error column, or without it and the event columns.
  const std::string without_error = header.substr(0, header.size() - kErrorColumn.size());
  std::string oldest = without_error;
  const std::size_t events = oldest.find(kEventColumns);
  if (events != std::string::npos) oldest.erase(events, kEventColumns.size());
  const bool old_format = line == oldest, no_error = old_format || line == without_error;
  if (upgraded) *upgraded = no_error;
  if (line != header && !no_error) {
    auto split = [](const std::string& text) {
      std::vector<std::string> fields;
      std::istringstream in(text);
      for (std::string f; std::getline(in, f, ',');) fields.push_back(f);
      return fields;
    };
    const auto have = split(line), want = split(header);
    std::size_t i = 0;
    while (i < have.size() && i < want.size() && have[i] == want[i]) ++i;
    fail("{}: this sweep file has other columns (column {}: '{}', this sweep's: '{}'); give a new --output", path.string(), i + 1,
         i < have.size() ? have[i] : "", i < want.size() ? want[i] : "");
  }
  const auto columns = std::count(header.begin(), header.end(), ',');
  for (int number = 2; std::getline(in, line); ++number) {
    if (line.empty()) continue;
    const auto expected = columns - (old_format ? 3 : 0) - (no_error ? 1 : 0);
    const auto fields = std::ptrdiff_t(io::split_csv_line(line, fmt::format("{}:{}", path.string(), number)).size());
    if (fields != expected + 1) fail("{}:{}: row has {} columns, the header {}", path.string(), number, fields, expected + 1);
    if (old_format) {  // not recorded then: empty fields
      const std::size_t at = nth_comma(line, kColumnsBeforeEvents - 1);
      line.insert(at == std::string::npos ? line.size() : at, ",,,");
    }
    if (no_error) line += ",";  // rows were written only for configurations that worked
    rows[config_columns(line)] = line;
  }
  return rows;
}

std::vector<std::string> sweep_articulators(const Corpus& corpus) { return articulator_names(corpus.layout); }

double training_cost(const SweepConfig& c, Eigen::Index frames, const FrontEnd& front_end, const AvModelOptions& model) {
  const double audio = feature_dims(front_end, c.features, c.context, model.lda_dims), visual = model.pca_components;
  const double joint = audio + (hmm::is_trajectory(c.method) ? 2.0 : 1.0) * visual;
  const double d2 = hmm::is_joint(c.method) ? joint * joint : 4.0 * visual * visual + audio * audio;
  return double(frames) * c.states * c.mixtures * (c.covariance.type == hmm::CovarianceType::full ? d2 : std::sqrt(d2));
}

namespace {

// A speaker field's data: the training selection's training split, the evaluated selection's evaluation
// splits, and (normalised, with @SPLIT) its recordings that give each evaluated speaker's statistics.
struct Streams {
  std::shared_ptr<const Dataset> train;
  std::vector<std::shared_ptr<const Dataset>> eval;
  std::shared_ptr<const Dataset> targets;
  std::string target_split;
};

// R-HMM's visual HMMs, each trained once per (speaker selection, N, M, covariance, seed) and shared by the
// groups that differ only in their audio features or context: the visual PCA sequences it is trained on
// come from the speaker's training split alone (loaded once), so the model is the same. A group that
// needs one another group is training waits for it.
class VisualModels {
 public:
  hmm::GmmHmm get(const std::string& key, const hmm::SequenceSet& visual, const hmm::MapperOptions& options, hmm::TrainingReport* report) {
    std::promise<Entry> promise;
    std::shared_future<Entry> future;
    bool mine = false;
    {
      const std::lock_guard lock(mutex_);
      auto it = entries_.find(key);
      if (it == entries_.end()) {
        future = promise.get_future().share();
        entries_.emplace(key, future);
        mine = true;
      } else {
        future = it->second;
      }
    }
    if (mine) {
      try {
        Entry e;
        e.model = hmm::train_visual_model(visual, options, {}, &e.report);
        ++trained_;
        promise.set_value(std::move(e));
      } catch (...) {
        promise.set_exception(std::current_exception());
      }
    }
    const Entry& e = future.get();  // rethrows the training's error for every group that shares it
    if (report) *report = e.report;
    return e.model;
  }
  int trained() const noexcept { return trained_.load(); }

 private:
  struct Entry {
    hmm::GmmHmm model;
    hmm::TrainingReport report;
  };
  std::mutex mutex_;
  std::map<std::string, std::shared_future<Entry>> entries_;
  std::atomic<int> trained_{0};
};

// Trains one group's model and scores it with each of the group's methods.
std::vector<SweepRow> run_group(const std::vector<SweepConfig>& group, const std::map<std::string, Streams>& data, const Corpus& corpus,
                                const DatasetOptions& d, const SweepOptions& options, VisualModels& visual_models) {
  const SweepConfig& first = group.front();
  const SpeakerField trained = parse_speaker_field(first.speaker, "sweep").trained();
  AvModelOptions o = options.model;
  o.normalization = trained.normalization;
  o.features = first.features;
  o.context = first.context;
  o.mapper.method = first.method;
  o.mapper.states = first.states;
  o.mapper.mixtures = first.mixtures;
  o.mapper.covariance = first.covariance.type;
  o.mapper.training.regularization = o.mapper.initialization.regularization = first.covariance.regularization;
  o.mapper.initialization.seed = first.seed;
  o.mapper.training.threads = 0;
  o.mapper.training.exchange = nullptr;  // every configuration is trained by one process
  if (first.method == hmm::MappingMethod::rhmm) {
    const std::string key = fmt::format("{}|N={}|M={}|cov={}|seed={}", trained.to_string(), first.states, first.mixtures,
                                        first.covariance.to_string(), first.seed);
    o.visual_model = [&visual_models, key](const hmm::SequenceSet& visual, const hmm::MapperOptions& mapper, hmm::TrainingReport* report) {
      return visual_models.get(key, visual, mapper, report);
    };
  }
  hmm::TrainingReport training;
  const auto start = std::chrono::steady_clock::now();
  AvModel model = train_av_model(*data.at(first.speaker).train, corpus, d, o, {}, &training);
  const double train_seconds = seconds_since(start);
  const Eigen::Index frames = data.at(first.speaker).train->frames();
  std::vector<SweepRow> rows;
  for (const auto& c : group) {
    model.mapper.method = c.method;
    SweepRow row;
    row.config = c;
    row.iterations = int(training.iterations.size());
    row.converged = training.converged;
    row.log_likelihood = training.iterations.empty() ? 0.0 : training.iterations.back().log_likelihood / double(frames);
    row.train_seconds = train_seconds;
    const auto synth_start = std::chrono::steady_clock::now();
    double hmmi_iterations = 0.0, utterances = 0.0;
    const Streams& s = data.at(c.speaker);
    // What the model knows of the evaluated speakers, once for all evaluation splits.
    std::vector<const Dataset*> splits;
    for (const auto& split : s.eval) splits.push_back(split.get());
    const TargetMap targets = evaluation_targets(model, distinct_speakers(splits), s.targets.get(), s.target_split + " split");
    for (const auto& split : s.eval) {
      const AvEvaluation e = evaluate_av_model(model, *split, false, 0, {}, targets);
      SweepRow::Scores scores;
      for (Eigen::Index a = 0; a < e.articulators.pooled.correlation.size(); ++a) {
        scores.cc.push_back(e.articulators.pooled.correlation(a));
        scores.nmse.push_back(e.articulators.pooled.nmse(a));
        scores.cc_sentence.push_back(e.articulators.sentence_mean.correlation(a));
      }
      row.splits.push_back(std::move(scores));
      for (const auto& r : e.reports) {
        hmmi_iterations += r.hmmi_iterations;
        row.hmmi_cap_hits += hmm::refines(c.method) && !r.hmmi_converged;
        row.hmmi_decreases += r.hmmi_decreases;
      }
      utterances += double(e.reports.size());
    }
    row.decreases = training.decreases;
    row.synth_seconds = seconds_since(synth_start);
    row.hmmi_iterations = utterances > 0 ? hmmi_iterations / utterances : 0.0;
    rows.push_back(std::move(row));
  }
  return rows;
}

// A group's outcome as one message between processes, and back.
std::string outcome_message(std::size_t group, const std::vector<SweepRow>& rows, const std::string& error) {
  nlohmann::json j = {{"group", group}, {"error", error}, {"rows", nlohmann::json::array()}};
  for (const auto& r : rows) {
    nlohmann::json splits = nlohmann::json::array();
    for (const auto& sc : r.splits) splits.push_back({{"cc", sc.cc}, {"nmse", sc.nmse}, {"cc_sentence", sc.cc_sentence}});
    j["rows"].push_back({{"method", hmm::to_string(r.config.method)}, {"iterations", r.iterations}, {"converged", r.converged},
                         {"log_likelihood", r.log_likelihood}, {"train_seconds", r.train_seconds}, {"synth_seconds", r.synth_seconds},
                         {"hmmi_iterations", r.hmmi_iterations}, {"decreases", r.decreases}, {"hmmi_cap_hits", r.hmmi_cap_hits},
                         {"hmmi_decreases", r.hmmi_decreases}, {"splits", splits}});
  }
  return j.dump();
}

struct Outcome {
  std::size_t group = 0;
  std::vector<SweepRow> rows;
  std::string error;
};

Outcome parse_outcome(const std::string& text, const std::vector<const std::vector<SweepConfig>*>& order) {
  const nlohmann::json j = nlohmann::json::parse(text);
  Outcome o;
  o.group = j.at("group").get<std::size_t>();
  if (o.group >= order.size()) fail("sweep: a result for group {} of {}", o.group, order.size());
  o.error = j.at("error").get<std::string>();
  const auto& group = *order[o.group];
  std::size_t i = 0;
  for (const auto& r : j.at("rows")) {
    if (i >= group.size()) fail("sweep: more rows than configurations in a result");
    SweepRow row;
    row.config = group[i++];
    row.iterations = r.at("iterations").get<int>();
    row.converged = r.at("converged").get<bool>();
    row.log_likelihood = r.at("log_likelihood").get<double>();
    row.train_seconds = r.at("train_seconds").get<double>();
    row.synth_seconds = r.at("synth_seconds").get<double>();
    row.hmmi_iterations = r.at("hmmi_iterations").get<double>();
    row.decreases = r.at("decreases").get<int>();
    row.hmmi_cap_hits = r.at("hmmi_cap_hits").get<int>();
    row.hmmi_decreases = r.at("hmmi_decreases").get<int>();
    for (const auto& sc : r.at("splits"))
      row.splits.push_back({sc.at("cc").get<std::vector<double>>(), sc.at("nmse").get<std::vector<double>>(),
                            sc.at("cc_sentence").get<std::vector<double>>()});
    o.rows.push_back(std::move(row));
  }
  return o;
}

constexpr int kRequest = 101, kAssign = 102, kResult = 103;

}  // namespace

void run_sweep(const Corpus& corpus, const std::vector<SweepConfig>& configs, const std::set<std::string>& done,
               const SweepOptions& options, const SweepCallbacks& callbacks) {
  // Group what is left by the model it trains.
  std::map<std::string, std::vector<SweepConfig>> groups;
  for (const auto& c : configs)
    if (!done.count(c.key())) groups[training_key(c)].push_back(c);
  if (groups.empty()) return;

  tbb::task_arena arena(hmm::worker_threads(options.threads, "sweep"));
  // Every speaker selection's splits, loaded once (under MPI each process computes a share of the features).
  std::map<std::string, Streams> data;
  DatasetOptions d = options.data;
  d.threads = options.threads;
  std::map<std::pair<std::string, std::string>, std::shared_ptr<const Dataset>> loaded;  // (selection, split) → data
  auto load = [&](const std::string& selection, const std::string& split) {
    auto& slot = loaded[{selection, split}];
    if (slot) return slot;
    const auto u = corpus.select(split, speakers_of(selection));
    if (u.empty()) fail("sweep: {} has no utterances in split '{}' for speaker {}", corpus.name, split, selection);
    slot = std::make_shared<const Dataset>(load_dataset(corpus, u, d, fmt::format("sweep: {} {}", selection, split)));
    if (callbacks.on_loaded) callbacks.on_loaded(selection, split, *slot);
    return slot;
  };
  for (const auto& [key, group] : groups)
    for (const auto& c : group) {
      if (data.count(c.speaker)) continue;
      const SpeakerField f = parse_speaker_field(c.speaker, "sweep");
      Streams s;
      s.train = load(f.train, options.train_split);
      for (const auto& split : options.eval_splits) s.eval.push_back(load(f.eval, split));
      if (!f.target_split.empty()) s.targets = load(f.eval, f.target_split);
      s.target_split = f.target_split;
      data.emplace(c.speaker, std::move(s));
    }

  // Largest models first, so that the last ones to finish are short.
  std::vector<const std::vector<SweepConfig>*> order;
  std::map<const std::vector<SweepConfig>*, double> cost;
  SweepProgress progress;
  for (const auto& [key, group] : groups) {
    order.push_back(&group);
    const double c = training_cost(group.front(), data.at(group.front().speaker).train->frames(), options.data.front_end, options.model);
    cost[&group] = c;
    progress.cost_total += c;
  }
  std::stable_sort(order.begin(), order.end(), [&](auto* a, auto* b) { return cost[a] > cost[b]; });
  VisualModels visual_models;
  auto compute = [&](std::size_t g) {
    Outcome out;
    out.group = g;
    try {
      out.rows = run_group(*order[g], data, corpus, d, options, visual_models);
    } catch (const std::exception& e) {
      out.error = e.what();
    }
    return out;
  };
  auto report = [&](const Outcome& out) {  // serialised by the callers
    progress.cost_done += cost.at(order[out.group]);
    progress.visual_models_trained = visual_models.trained();
    if (!out.error.empty()) {
      for (const auto& c : *order[out.group])
        if (callbacks.on_error) callbacks.on_error(c, out.error, progress);
      return;
    }
    for (const auto& row : out.rows)
      if (callbacks.on_row) callbacks.on_row(row, progress);
  };

  Processes* processes = options.data.processes;
  if (processes && processes->distributed()) {
    // MPI: rank 0 hands the groups out in that order as ranks ask, and reports
    // (writes) every outcome; it also works through the queue itself on a
    // thread of its own (only its main thread calls MPI).
    std::mutex queue;
    std::size_t next = 0;
    auto take = [&]() -> long {
      std::lock_guard lock(queue);
      return next < order.size() ? long(next++) : -1;
    };
    if (!processes->root()) {
      for (;;) {
        processes->send(0, kRequest, "");
        const long g = std::stol(processes->receive_from(0, kAssign));
        if (g < 0) break;
        const Outcome out = arena.execute([&] { return compute(std::size_t(g)); });
        processes->send(0, kResult, outcome_message(out.group, out.rows, out.error));
      }
      return;
    }
    std::deque<Outcome> local;
    std::mutex local_lock;
    std::atomic<bool> local_done{false};
    std::thread worker([&] {
      for (long g; (g = take()) >= 0;) {
        Outcome out = arena.execute([&] { return compute(std::size_t(g)); });
        std::lock_guard lock(local_lock);
        local.push_back(std::move(out));
      }
      local_done = true;
    });
    int active = processes->size() - 1;
    auto drain = [&] {
      for (;;) {
        std::unique_lock lock(local_lock);
        if (local.empty()) return;
        Outcome out = std::move(local.front());
        local.pop_front();
        lock.unlock();
        report(out);
      }
    };
    while (active > 0 || !local_done) {
      drain();
      if (auto m = processes->receive(kAnyTag, 20)) {
        if (m->tag == kRequest) {
          const long g = take();
          processes->send(m->from, kAssign, std::to_string(g));
          if (g < 0) --active;
        } else if (m->tag == kResult) {
          report(parse_outcome(m->bytes, order));
        }
      }
    }
    worker.join();
    drain();
    return;
  }

  // One process: one worker per thread takes the next group in that order
  // (nested training and synthesis parallelism fills the threads once the
  // queue runs dry).
  std::mutex reporting;
  std::atomic<std::size_t> next{0};
  arena.execute([&] {
    tbb::task_group workers;
    for (int w = 0; w < arena.max_concurrency(); ++w) workers.run([&] {
      for (std::size_t g; (g = next++) < order.size();) {
        const Outcome out = compute(g);
        std::lock_guard lock(reporting);
        report(out);
      }
    });
    workers.wait();
  });
}

}  // namespace avmap::pipeline
