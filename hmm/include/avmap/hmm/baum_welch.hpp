// Baum-Welch training of a GMM-HMM over many variable-length sequences, and
// the parallel scoring and decoding of a sequence set (SPEC §1.1, §5).
//
// The E-step runs in three parallel phases whose work split does not depend
// on the thread count, and nothing is summed across threads, so a trained
// model is bit-identical for any number of threads:
//   1. component log-joints of fixed blocks of frames (one GEMM each);
//   2. forward-backward per sequence (posteriors, transition counts);
//   3. per component, its occupancy, mean and covariance statistics over all
//      frames in frame order, two-pass (centred on the new mean), from the
//      frames whose posterior exceeds posterior_threshold (SPEC §5).
#pragma once

#include "avmap/hmm/emissions.hpp"
#include "avmap/hmm/forward_backward.hpp"
#include "avmap/hmm/model.hpp"
#include "avmap/hmm/sequences.hpp"
#include "avmap/kernels/regularize.hpp"

#include <cstdint>
#include <functional>
#include <span>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace avmap::hmm {

class BlockExchange;

// Statistics blocks (SPEC §1.1, a fixed reduction order): consecutive
// sequences of at least `block_frames` frames in all (default
// kStatisticsBlockFrames; the last block may have fewer), a function of the
// sequence lengths and that size only. Every sum of an
// iteration (log-likelihood, transition and first-frame counts, occupancies,
// component sums and second moments) is formed per block, and the blocks are
// combined in block order, so a trained model is bit-identical however the
// blocks are spread over threads or processes. Block b holds sequences
// [bounds[b], bounds[b + 1]).
inline constexpr Eigen::Index kStatisticsBlockFrames = 8192;
inline constexpr Eigen::Index kMaxBlockFrames = Eigen::Index(1) << 40;
// The size changes the order of the sums, so the trained model's last bits (a
// relative 1e-12 or so, results/distributed/README.md); at a given size the
// model is the same for any number of threads and processes. Smaller blocks
// let more processes share a small corpus (a rank needs one block).
std::vector<Eigen::Index> statistics_blocks(const std::vector<Eigen::Index>& lengths, Eigen::Index block_frames = kStatisticsBlockFrames);
std::vector<Eigen::Index> statistics_blocks(const SequenceSet& data, Eigen::Index block_frames = kStatisticsBlockFrames);

struct TrainingOptions {
  int max_iterations = 100;
  // Converged when 0 ≤ (L_i − L_{i−1}) / |L_{i−1}| < tolerance (0: never).
  // A decrease beyond kLikelihoodSlack is never convergence: it is an event
  // of its iteration (IterationRecord::decreased) and counted in the report.
  double tolerance = 1e-4;
  int threads = 0;  // 0: all cores
  DensityForm density = DensityForm::automatic;
  // The natural-form densities' arithmetic (single: float features and GEMM,
  // statistics still accumulated in double; see results/engine/precision.md
  // for what it changes).
  kernels::Precision precision = kernels::Precision::double_precision;
  // With single precision: finish in double. train() iterates in single until
  // the tolerance is met, or the log-likelihood falls (the change is down to
  // single precision's rounding; the fall is counted), or max_iterations − 2
  // are done; then in double until the tolerance is met between two double
  // iterations (within max_iterations), so that
  // the model it returns is a double iteration's and its convergence is judged
  // in double (results/engine/precision.md: how close to the double model).
  // The iteration that switches compares a double log-likelihood with a single
  // one: it is not judged for a decrease, and says so in its events.
  bool finish_in_double = false;
  // Bounded densities (full covariances, double precision): a pair's exact
  // density is computed only where a bound carried from the previous
  // iteration's distances cannot put it more than bound_margin nats below the
  // frame's computed best; skipped pairs have posterior 0. Each iteration
  // reports the fraction computed and an upper bound on the exact
  // log-likelihood, which lies between the two (density_bound.hpp says what
  // is guaranteed). Costs 4 bytes per held frame and component.
  bool bounded_densities = false;
  double bound_margin = 40.0;
  kernels::CovarianceRegularization regularization;
  // Frames whose posterior for a component is at most this (of the frame's
  // unit mass) are left out of that component's mean and covariance
  // statistics; 0 keeps every frame (dense statistics).
  double posterior_threshold = 1e-10;
  // A component whose occupancy Σ_t γ_t(j, m) is below this is re-seeded
  // (split from the heaviest component of its state); a state whose total
  // occupancy is below it keeps its parameters. Both are reported.
  double min_occupancy = 1e-3;
  bool update_initial = true;
  bool update_transitions = true;
  bool update_weights = true;
  bool update_means = true;
  bool update_covariances = true;
  // The E-step holds the log-joints (then posteriors) of a wave of statistics blocks at a time: as many
  // blocks as fit in this many bytes (frames × components doubles), at least two per thread, the
  // waves of equal size. The trained model does not depend on it.
  std::size_t e_step_bytes = std::size_t(256) << 20;
  // Frames in a statistics block at least (statistics_blocks); 1 … 2^40.
  Eigen::Index block_frames = kStatisticsBlockFrames;
  // Several processes (MPI): each computes the E-step of its own statistics
  // blocks and this shares them; null: one process does every block.
  BlockExchange* exchange = nullptr;
};



// A command line's training precision: double, single, or mixed (single, finishing in double): sets
// options.precision and options.finish_in_double; anything else is an avmap::Error naming `who`.
void parse_training_precision(std::string_view text, std::string_view who, TrainingOptions& options);

// Contiguous ranges of blocks for `ranks` processes, balanced by frames:
// rank r owns blocks [first[r], first[r + 1]).
std::vector<Eigen::Index> assign_blocks(const std::vector<Eigen::Index>& lengths, const std::vector<Eigen::Index>& bounds, int ranks);
std::vector<Eigen::Index> assign_blocks(const SequenceSet& data, const std::vector<Eigen::Index>& bounds, int ranks);
// The sequences [first, last) that rank `rank` of `ranks` needs the frames of
// to train on `lengths` (its statistics blocks'; first == last: none), what a
// SequenceShard of that rank holds at least.
std::pair<Eigen::Index, Eigen::Index> shard_sequences(const std::vector<Eigen::Index>& lengths, Eigen::Index block_frames, int rank,
                                                      int ranks);

// How the processes of one training share statistics (accumulator.hpp: a
// block's, a tree node's and a message's layout are one). Each rank computes
// its own blocks; the small per-block sums (log-likelihoods, transitions) are
// gathered, and the component moments are merged up a binary tree over the
// blocks that is fixed by the data alone: a node whose halves lie on two
// ranks is computed by the rank of its first block, which receives the other
// half from the rank that holds it; the root is broadcast. Every operation
// is called in the same order on every rank.
class BlockExchange {
 public:
  virtual ~BlockExchange() = default;
  virtual int rank() const = 0;
  virtual int ranks() const = 0;
  // owned[r]: how many doubles rank r contributes; every rank's, in rank order.
  virtual std::vector<double> allgather(std::span<const double> mine, const std::vector<std::size_t>& owned) = 0;
  virtual void send(int to, std::span<const double> values) = 0;
  virtual void receive(int from, std::span<double> into) = 0;  // exactly into.size() doubles
  virtual void broadcast(std::span<double> values, int root) = 0;
};

struct IterationRecord {
  int iteration = 0;              // 1-based
  double log_likelihood = 0.0;    // Σ log p(X_s | λ) of the model entering this iteration
  double relative_change = 0.0;   // (L_i − L_{i−1}) / |L_{i−1}|; 0 on the first
  double seconds = 0.0;           // wall time of this iteration (E- and M-step)
  struct PhaseSeconds {
    double densities = 0.0;         // E-step phase 1: component log-joints
    double forward_backward = 0.0;  // phase 2
    double statistics = 0.0;        // phase 3: occupancies, means, covariances
    double waiting = 0.0;           // for the slowest process: the gather of the small per-block sums (0 alone)
    double exchange = 0.0;          // then merging the moments up the tree across processes and the broadcast (0 alone)
    double maximization = 0.0;      // combining the blocks, M-step and re-factorisation
  } phase_seconds;
  double exchanged_bytes = 0.0;     // statistics this process sent and received (collectives counted by their buffers; 0 alone)
  double reduced_bytes = 0.0;       // the size of one iteration's reduced statistics (0 alone)
  double statistics_fraction = 1.0;  // fraction of (frame, component) pairs kept by the threshold
  // Bounded densities: the fraction of (frame, component) pairs computed exactly, and an upper bound on
  // the exact log-likelihood (log_likelihood, with the skipped pairs at zero, is a lower bound on it).
  // Without them (bounded false): 1 and log_likelihood.
  bool bounded = false;
  double exact_fraction = 1.0;
  double log_likelihood_bound = 0.0;
  DensityForm density = DensityForm::cholesky;  // the kernel the E-step used
  kernels::Precision precision = kernels::Precision::double_precision;  // the natural form's arithmetic this iteration
  std::vector<std::string> events;  // what the M-step repaired, re-seeded or kept; a decrease
  bool decreased = false;           // L_i < L_{i−1} beyond kLikelihoodSlack (EM must not do that)
};

// EM never lowers the log-likelihood; a relative decrease up to this is rounding (SPEC §1.1).
inline constexpr double kLikelihoodSlack = 1e-9;

struct TrainingReport {
  std::vector<IterationRecord> iterations;
  bool converged = false;
  int decreases = 0;  // iterations whose log-likelihood fell beyond kLikelihoodSlack
  double seconds = 0.0;
};

using IterationCallback = std::function<void(const IterationRecord&)>;

// Throws avmap::Error naming `who` unless a model of N states and M mixtures
// can be trained on `data`: at least one frame per component (N·M ≤ the
// frames, with the limit in the message) and training buffers that fit in
// this machine's memory (about 8·(S·N² + T·N·M + 3·N·M·d²) bytes for S
// sequences of T frames in all).
void check_trainable(std::int64_t states, std::int64_t mixtures, const SequenceSet& data, std::string_view who);

// Throws unless 1 ≤ block_frames ≤ kMaxBlockFrames (the message names --block-frames).
void validate_block_frames(std::int64_t block_frames);

// Throws naming `who` unless the floors are finite and non-negative.
void validate(const kernels::CovarianceRegularization& regularization, std::string_view who);

struct ComponentStatistics;

// What one E-step found (BaumWelch::expectation).
struct ExpectedStatistics;

// Baum-Welch one iteration at a time, keeping its buffers and worker
// threads between iterations (train() is a loop over iterate()).
class BaumWelch {
 public:
  // Validates model, data and options; `model` is updated in place by
  // iterate() and must outlive this object, as must `data`.
  BaumWelch(GmmHmm& model, const SequenceSet& data, const TrainingOptions& options = {});
  // Training on a set spread over processes: this one holds `data.held`,
  // which must include its statistics blocks' sequences (shard_sequences);
  // the model is the one the whole set held everywhere gives, bit for bit.
  BaumWelch(GmmHmm& model, SequenceShard data, const TrainingOptions& options = {});
  ~BaumWelch();
  BaumWelch(const BaumWelch&) = delete;
  BaumWelch& operator=(const BaumWelch&) = delete;

  // One E-step (the log-likelihood of the current model) and M-step.
  IterationRecord iterate();
  // Call after changing the model from outside (e.g. tying or resetting
  // parameters) between iterations: re-validates and re-factors it.
  void model_changed();
  // The natural-form densities' arithmetic from the next iteration on (TrainingOptions::precision). After a
  // change the next iteration's log-likelihood is not compared with the previous one for a decrease.
  void set_precision(kernels::Precision precision);
  // One E-step of the current model and no M-step, for a caller that does
  // its own (e.g. the Python package's MAP updates); the model is unchanged.
  ExpectedStatistics expectation();

 private:
  struct State;
  std::unique_ptr<State> state_;
};

// Trains `model` in place, starting from its current parameters. Throws
// avmap::Error if the data do not match the model or a sequence has zero
// likelihood under it.
TrainingReport train(GmmHmm& model, const SequenceSet& data, const TrainingOptions& options = {},
                     const IterationCallback& on_iteration = {});
TrainingReport train(GmmHmm& model, SequenceShard data, const TrainingOptions& options = {},
                     const IterationCallback& on_iteration = {});

// log p(X_s | λ) of every sequence, in parallel.
std::vector<double> score(const GmmHmm& model, const SequenceSet& data, int threads = 0,
                          DensityForm density = DensityForm::automatic);

// The Viterbi path of every sequence, in parallel.
std::vector<ViterbiPath> decode(const GmmHmm& model, const SequenceSet& data, int threads = 0,
                                DensityForm density = DensityForm::automatic);

// Posterior-weighted statistics of `data` (Rabiner 1989 eqs. 52–53; Fu et
// al. 2005 eq. 2): per component k, occupancy n_k = Σ_t γ_t(k), mean
// Σ_t γ_t(k) x_t / n_k and covariance Σ_t γ_t(k)(x_t − μ_k)(x_t − μ_k)ᵀ / n_k
// (or its diagonal), over the frames with γ_t(k) > posterior_threshold.
// posteriors is T_total×K, one row per frame of `data`. A component with no
// mass gets zero mean and covariance (its occupancy says so).
struct ComponentStatistics {
  Eigen::VectorXd occupancy;                 // K
  Eigen::MatrixXd means;                     // d×K
  std::vector<Eigen::MatrixXd> covariances;  // full: K of d×d
  Eigen::MatrixXd variances;                 // diagonal: d×K
  Eigen::Index kept_pairs = 0;               // (frame, component) pairs above the threshold
};
ComponentStatistics component_statistics(const SequenceSet& data, const RowMatrix& posteriors, CovarianceType type,
                                         double posterior_threshold = 1e-10, int threads = 0);

struct ExpectedStatistics {
  double log_likelihood = 0.0;     // Σ log p(X_s | λ)
  Eigen::VectorXd initial;         // N: Σ_s γ_0(j)
  Eigen::MatrixXd transitions;     // N×N: Σ_s Σ_t ξ_t(i, j)
  ComponentStatistics components;  // per component, over the frames above the posterior threshold
};

struct Posteriors {
  RowMatrix components;                 // T_total×K: γ_t(j, m), frames in data order
  std::vector<double> log_likelihoods;  // per sequence
};

// Component posteriors of every frame (phases 1–2 of the E-step).
Posteriors posteriors(const GmmHmm& model, const SequenceSet& data, int threads = 0,
                      DensityForm density = DensityForm::automatic);

}  // namespace avmap::hmm
