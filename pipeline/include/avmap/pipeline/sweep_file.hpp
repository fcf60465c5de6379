// A sweep file (sweep.hpp): one CSV row per configuration — its columns
// (sweep_grid.hpp), what training and evaluation gave, the scores per
// evaluation split and articulator, and why a configuration failed — written
// and read through one description of the columns, which also reads the files
// of earlier versions (from before the event columns, and before the error
// column), and carries a row between the processes of an MPI sweep.
#pragma once

#include "avmap/pipeline/sweep_grid.hpp"

#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace avmap::pipeline {

struct SweepRow {
  SweepConfig config;
  int iterations = 0;
  bool converged = false;
  double log_likelihood = 0.0;  // per training frame, at the last iteration
  double train_seconds = 0.0;   // transforms + HMM training (shared by LMS-HMM and HMMI)
  double synth_seconds = 0.0;   // synthesis of every evaluation utterance, one thread's worth of work
  double hmmi_iterations = 0.0;  // mean EM iterations per utterance (HMMI only)
  int decreases = 0;             // Baum-Welch iterations that lowered the log-likelihood
  int hmmi_cap_hits = 0;         // evaluation utterances whose HMMI EM stopped at the iteration cap
  int hmmi_decreases = 0;        // HMMI M-steps that lowered log p(a, v̂ | λ), over those utterances
  // Per evaluation split, per articulator: pooled CC and NMSE and the
  // sentence-mean CC.
  struct Scores {
    std::vector<double> cc, nmse, cc_sentence;
    double mean_cc() const;  // over the articulators (the paper's "average CC")
  };
  std::vector<Scores> splits;  // in SweepOptions::eval_splits order
};

// The CSV header for these splits and articulators.
std::string sweep_header(const std::vector<std::string>& eval_splits, const std::vector<std::string>& articulators);
// A row as its line of a file with `header`, and back (`where` names the line in errors). The file's
// numbers have fixed digits; `exact` writes each in the shortest form that reads back to it (how an MPI
// rank sends its rows to rank 0, which writes them), so that parse_sweep_row(format_sweep_row(row, true))
// is `row` bit for bit (the mean CC columns are the articulators' means, not read). A row of a
// configuration that failed, or an upgraded row's unrecorded fields, is not a SweepRow: parsing refuses it.
std::string format_sweep_row(const SweepRow& row, bool exact = false);
SweepRow parse_sweep_row(const std::string& line, const std::string& header, std::string_view where);
// The row of a configuration that failed: its columns, empty results, and in
// the last column ("error") the message (on one line, a quoted CSV field where it must be).
std::string format_failed_sweep_row(const SweepConfig& config, const std::string& error, const std::string& header);
// Whether a line of a sweep file is a failed configuration's (a rerun retries it).
bool sweep_row_failed(const std::string& line);

// The configurations of an existing sweep file: key → its CSV line.
// A missing file is an empty sweep. A file written before the error column
// existed (and before the decreases, hmmi_cap_hits and hmmi_decreases
// columns) is read with those fields empty (not recorded), and `upgraded`
// (when given) says so. Throws avmap::Error naming the file if its header
// differs otherwise (another grid's splits or articulators).
std::map<std::string, std::string> read_sweep_file(const std::filesystem::path& path, const std::string& header,
                                                   bool* upgraded = nullptr);

}  // namespace avmap::pipeline
