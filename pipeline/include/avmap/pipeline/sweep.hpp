// Parameter sweeps over audio-to-visual models: a grid of configurations
// (sweep_grid.hpp), each trained on the training split and scored on the
// evaluation splits, run in parallel (threads, or MPI ranks: run_work_queue
// in distributed.hpp), one CSV row per configuration (sweep_file.hpp),
// resumable (a configuration whose row is already in the file is not run
// again).
//
// LMS-HMM and HMMI share their joint HMM: configurations that differ only in
// that method are trained once and evaluated with both synthesis methods.
#pragma once

#include "avmap/pipeline/av_model.hpp"
#include "avmap/pipeline/sweep_file.hpp"
#include "avmap/pipeline/adaptation.hpp"
#include "avmap/pipeline/sweep_grid.hpp"

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

namespace avmap::pipeline {

struct SweepOptions {
  std::string train_split = "train";
  std::vector<std::string> eval_splits = {"validation", "test"};
  DatasetOptions data;
  AvModelOptions model;  // everything but what the grid sets
  int threads = 0;       // 0: all cores
  // Configurations with an adaptation (a speaker field's ~METHOD): the model adapted to the evaluated
  // speaker on its audio of adapt_split, with these options (their method is the field's), before scoring.
  AdaptationOptions adaptation;
  std::string adapt_split = "validation";
};

// The cost model of the schedule and of the ETA: the Baum-Welch work of
// training the configuration's model, frames × N × M × d² with d the
// dimension of the HMM it trains ([a; v] for LMS-HMM and HMMI, [v, Δv] and
// the remapped audio for R-HMM), in arbitrary units.
double training_cost(const SweepConfig& config, Eigen::Index frames, const FrontEnd& front_end, const AvModelOptions& model);

struct SweepProgress {
  double cost_done = 0.0;   // of the configurations reported so far (rows and failures)
  double cost_total = 0.0;  // of every configuration this run does
  int visual_models_trained = 0;  // R-HMM visual HMMs this process has trained so far (one per speaker, N, M, cov, seed)
};

// Runs the configurations of `configs` whose key is not in `done`, in
// parallel. Each speaker selection's splits are loaded once (`on_loaded` is
// told each, with the utterances the corpus policy skipped); `on_row` is
// called (serialised) as each configuration finishes, `on_error` for one
// whose training or evaluation threw (the sweep goes on).
struct SweepCallbacks {
  std::function<void(const std::string& speaker, const std::string& split, const Dataset& data)> on_loaded;
  std::function<void(const SweepRow& row, const SweepProgress& progress)> on_row;
  std::function<void(const SweepConfig& config, const std::string& error, const SweepProgress& progress)> on_error;
};
void run_sweep(const Corpus& corpus, const std::vector<SweepConfig>& configs, const std::set<std::string>& done,
               const SweepOptions& options, const SweepCallbacks& callbacks);

// The articulators of a corpus format that a sweep scores.
std::vector<std::string> sweep_articulators(const Corpus& corpus);

}  // namespace avmap::pipeline
