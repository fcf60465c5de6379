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

// Configurations that train the same model: LMS-HMM and HMMI share one, lms-mlpg and hmmi-mlpg another,
// and configurations evaluated on other speakers (or with other target statistics) share it too.
std::string training_key(SweepConfig c) {
  c.method = hmm::model_method(c.method);
  c.speaker = parse_speaker_field(c.speaker, "sweep").trained().to_string();
  return c.key();
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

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
// needs a model that another group is still training waits for it.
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
  AvModelOptions o = options_for(first, options.model);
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
    model.adaptation.reset();
    model.front_end = d.front_end;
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
    std::vector<std::shared_ptr<const Dataset>> eval = s.eval;
    const SpeakerField field = parse_speaker_field(c.speaker, "sweep");
    if (!field.adaptation.empty()) {
      // Adapted to the evaluated speaker on its audio of the adaptation split (as eval --adapt-split), and with
      // VTLN its evaluation splits read again at the warp.
      AdaptationOptions a = options.adaptation;
      a.method = parse_adaptation_method(field.adaptation, "sweep", a.vtln);
      a.threads = 0;
      const std::vector<Utterance> own = corpus.select(options.adapt_split, speakers_of(field.eval));
      if (own.empty()) fail("sweep: {} has no utterances of {} in split '{}' to adapt on", corpus.name, field.eval, options.adapt_split);
      std::vector<Recording> recordings;
      for (const Utterance& u : own) recordings.push_back(utterance_recording(corpus, u));
      const auto t = targets.find(field.eval);
      model.adapt(adapt_to_recordings(model, recordings, a, fmt::format("{} {} split", field.eval, options.adapt_split),
                                      t == targets.end() ? TargetStatistics{} : t->second));
      if (model.front_end != d.front_end) {
        DatasetOptions warped = d;
        warped.front_end = model.front_end;
        warped.on_progress = {};
        for (std::size_t i = 0; i < eval.size(); ++i)
          eval[i] = std::make_shared<const Dataset>(load_dataset(corpus, corpus.select(options.eval_splits[i], speakers_of(field.eval)), warped,
                                                                 fmt::format("sweep: {} {} at warp {}", field.eval, options.eval_splits[i],
                                                                             model.front_end.audio.warp)));
      }
    }
    for (const auto& split : eval) {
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

// One process's work queue: one worker per thread of `arena` takes the next item of [0, count) in order;
// `report` is called serialised, as items finish (nested training and synthesis parallelism fills the
// threads once the queue runs dry). The MPI one is run_work_queue (distributed.hpp).
template <class Compute, class Report>
void run_local_queue(tbb::task_arena& arena, std::size_t count, Compute&& compute, Report&& report) {
  std::mutex reporting;
  std::atomic<std::size_t> next{0};
  arena.execute([&] {
    tbb::task_group workers;
    for (int w = 0; w < arena.max_concurrency(); ++w) workers.run([&] {
      for (std::size_t i; (i = next++) < count;) {
        const auto out = compute(i);
        std::lock_guard lock(reporting);
        report(out);
      }
    });
    workers.wait();
  });
}

struct Outcome {
  std::size_t group = 0;
  std::vector<SweepRow> rows;
  std::string error;
};

// A group's outcome as one message between processes (its rows as sweep-file lines, every number exact), and back.
std::string outcome_message(const Outcome& o) {
  nlohmann::json j = {{"group", o.group}, {"error", o.error}, {"rows", nlohmann::json::array()}};
  for (const auto& r : o.rows) j["rows"].push_back(format_sweep_row(r, true));
  return j.dump();
}

Outcome parse_outcome(const std::string& text, const std::vector<const std::vector<SweepConfig>*>& order, const std::string& header) {
  const nlohmann::json j = nlohmann::json::parse(text);
  Outcome o;
  o.group = j.at("group").get<std::size_t>();
  if (o.group >= order.size()) fail("sweep: a result for group {} of {}", o.group, order.size());
  o.error = j.at("error").get<std::string>();
  const auto& group = *order[o.group];
  for (const auto& line : j.at("rows")) {
    SweepRow row = parse_sweep_row(line.get<std::string>(), header, fmt::format("sweep: the result of group {}", o.group));
    if (o.rows.size() >= group.size() || row.config.key() != group[o.rows.size()].key())
      fail("sweep: a result for group {} has a row of another configuration ({})", o.group, row.config.key());
    o.rows.push_back(std::move(row));
  }
  return o;
}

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
    // MPI: the groups handed out in that order as ranks ask; rank 0 reports (writes) every outcome.
    const std::string header = sweep_header(options.eval_splits, sweep_articulators(corpus));
    run_work_queue(
        *processes, order.size(), [&](std::size_t g) { return outcome_message(arena.execute([&] { return compute(g); })); },
        [&](const std::string& message) { report(parse_outcome(message, order, header)); });
    return;
  }
  run_local_queue(arena, order.size(), compute, report);
}

}  // namespace avmap::pipeline
