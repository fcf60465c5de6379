#include "avmap/hmm/streaming.hpp"

#include "avmap/kernels/simd.hpp"

#include "delta_trajectory.hpp"
#include "synthesis.hpp"

#include <algorithm>
#include <optional>
#include <vector>

namespace avmap::hmm {
namespace {

// Rows of the frames [first, end) of a stream: appended at the end, dropped at the front.
class Rows {
 public:
  explicit Rows(Eigen::Index cols) : cols_(cols) {}
  void push(const double* row) { data_.insert(data_.end(), row, row + cols_); }
  void drop_front(Eigen::Index rows) {
    start_ += std::size_t(rows * cols_);
    if (start_ > data_.size() / 2) {
      data_.erase(data_.begin(), data_.begin() + std::ptrdiff_t(start_));
      start_ = 0;
    }
  }
  Eigen::Index rows() const noexcept { return Eigen::Index((data_.size() - start_) / std::size_t(cols_)); }
  ConstRowMap view(Eigen::Index from, Eigen::Index count) const { return {data_.data() + start_ + std::size_t(from * cols_), count, cols_}; }
  RowMatrix copy(Eigen::Index from, Eigen::Index count) const { return view(from, count); }

 private:
  Eigen::Index cols_;
  std::vector<double> data_;
  std::size_t start_ = 0;
};

}  // namespace

struct StreamingSynthesizer::State {
  const CrossModalHmm& mapper;
  std::shared_ptr<const SynthesisCache> cache;
  int lag;
  Rows audio, log_joint;        // frames [first, frames_in)
  Eigen::Index first = 0;       // the first frame not yet decided
  Eigen::Index frames_in = 0, frames_out = 0;
  std::optional<OnlineViterbi> viterbi;
  std::vector<double> out;
  bool finished = false;
  EmissionScratch emission_scratch;
  // R-HMM and the MLPG mappers: the last decided frame.
  std::optional<Eigen::RowVectorXd> previous;
  // HMMI and hmmi-mlpg: log p(q_first | decided frames), the window's chain, the last window's estimates of its frames after the first.
  Eigen::VectorXd log_prior;
  Chain window_chain;
  RowMatrix estimates;
  long hmmi_iterations = 0, hmmi_windows = 0;

  State(const CrossModalHmm& m, int l)
      : mapper(m), cache(m.cache_for_synthesis()), lag(l), audio(m.audio_dim), log_joint(cache->audio->components()) {}

  int mixtures() const { return cache->audio_mixtures; }

  void emit(const RowMatrix& visual, Eigen::Index rows) {
    for (Eigen::Index r = 0; r < rows; ++r) out.insert(out.end(), visual.row(r).data(), visual.row(r).data() + visual.cols());
    frames_out += rows;
  }

  void add_log_joints(Eigen::Index from, Eigen::Index count) {
    RowMatrix lj(count, cache->audio->components());
    cache->audio->log_joint(audio.view(from, count), lj, emission_scratch);
    for (Eigen::Index r = 0; r < count; ++r) {
      log_joint.push(lj.row(r).data());
      viterbi->push({lj.row(r).data(), std::size_t(lj.cols())});
    }
  }

  // The best component of each state in `states` at window frames [0, states.size()) (ties: the lowest, as viterbi()).
  std::vector<int> components_of(std::span<const std::int32_t> states) const {
    const int m = mixtures();
    std::vector<int> k(states.size());
    for (std::size_t i = 0; i < states.size(); ++i)
      k[i] = states[i] * m + best_component(log_joint.view(Eigen::Index(i), 1).data(), states[i], m);
    return k;
  }

  RowMatrix lms_estimates(Eigen::Index from, std::span<const std::int32_t> states) const {
    const std::vector<int> s(states.begin(), states.end());
    return cache->lms->conditional_mean(audio.view(from, Eigen::Index(states.size())), s,
                                        log_joint.copy(from, Eigen::Index(states.size())));
  }

  // lms-mlpg's trajectory over the window [first, frames_in), after the last decided frame; `window`:
  // the window's sentence (JointPrecisions::cross_only suffices).
  RowMatrix mlpg_start(std::span<const std::int32_t> states, const detail::JointPrecisions::Sentence& window) const {
    return cache->mlpg().component_trajectory(window, components_of(states), previous ? &*previous : nullptr);
  }

  // Decides frames [first, first + count) of the window [first, frames_in).
  void decide(Eigen::Index count) {
    const Eigen::Index window = frames_in - first;
    std::vector<std::int32_t> states(static_cast<std::size_t>(window));
    viterbi->trace(first, states);
    RowMatrix decided;
    switch (mapper.method) {
      case MappingMethod::lms:
        decided = lms_estimates(0, std::span(states).first(std::size_t(count)));
        break;
      case MappingMethod::rhmm: {
        const std::vector<int> k = components_of(states);
        decided = previous ? smooth_trajectory(mapper.visual, k, *previous) : smooth_trajectory(mapper.visual, k);
        previous = decided.row(count - 1);
        break;
      }
      case MappingMethod::lms_mlpg:
        decided = mlpg_start(states, cache->joint->cross_only(audio.view(0, window)));
        previous = decided.row(count - 1);
        break;
      case MappingMethod::hmmi:
      case MappingMethod::hmmi_mlpg: {
        const bool trajectory = mapper.method == MappingMethod::hmmi_mlpg;
        const auto sentence = cache->joint->sentence(audio.view(0, window), log_joint.copy(0, window), emission_scratch);
        const Eigen::Index carried = std::min<Eigen::Index>(estimates.rows(), window);
        // The start: the last window's estimates, LMS-HMM's (lms-mlpg's) for the frames new to this one.
        RowMatrix start(window, mapper.visual_dim);
        if (carried < window && trajectory) start = mlpg_start(states, sentence);
        if (carried < window && !trajectory)
          start.bottomRows(window - carried) = lms_estimates(carried, std::span(states).subspan(std::size_t(carried)));
        if (carried > 0) start.topRows(carried) = estimates.topRows(carried);
        const detail::SynthesisWindow in_stream{first > 0 ? &window_chain : nullptr, previous ? &*previous : nullptr};  // previous: hmmi-mlpg only
        HmmiResult r = trajectory ? cache->mlpg().refine(sentence, std::move(start), mapper.hmmi, in_stream)
                                  : cache->hmmi().refine(sentence, std::move(start), mapper.hmmi, in_stream);
        hmmi_iterations += r.iterations;
        ++hmmi_windows;
        decided = std::move(r.visual);
        estimates = decided.bottomRows(window - count);
        advance_prior(trajectory ? detail::delta_frames(decided.topRows(count), in_stream.previous) : RowMatrix(decided.topRows(count)), count);
        if (trajectory) previous = decided.row(count - 1);
        break;
      }
    }
    emit(decided, count);
    audio.drop_front(count);
    log_joint.drop_front(count);
    first += count;
  }

  // HMMI: the forward message through the decided frames [first, first + count) at their estimates (for
  // hmmi-mlpg, their [v; Δv]).
  void advance_prior(const RowMatrix& visual, Eigen::Index count) {
    const detail::JointPrecisions& h = *cache->joint;
    const Chain& chain = h.chain();
    const int n = chain.states, m = h.mixtures();
    if (log_prior.size() == 0) log_prior = chain.log_initial;
    const auto s = h.sentence(audio.view(0, count), log_joint.copy(0, count), emission_scratch);
    RowMatrix joint;
    h.log_joint(s, visual, joint);
    Eigen::VectorXd alpha(n), terms(n);
    for (Eigen::Index t = 0; t < count; ++t) {
      for (int j = 0; j < n; ++j) alpha(j) = log_prior(j) + kernels::log_sum_exp({joint.row(t).data() + j * m, std::size_t(m)});
      alpha.array() -= kernels::log_sum_exp({alpha.data(), std::size_t(n)});
      for (int j = 0; j < n; ++j) {
        for (int i = 0; i < n; ++i) terms(i) = alpha(i) + chain.log_transition_rows(i, j);
        log_prior(j) = kernels::log_sum_exp({terms.data(), std::size_t(n)});
      }
    }
    window_chain = chain;
    window_chain.log_initial = log_prior;
    window_chain.initial = exp_exact(log_prior);
  }
};

StreamingSynthesizer::StreamingSynthesizer(const CrossModalHmm& mapper, int lag) {
  validate(mapper, "stream");
  if (lag < 0) fail("stream: the lag must be at least 0 frames, got {}", lag);
  state_ = std::make_unique<State>(mapper, lag);
}

StreamingSynthesizer::~StreamingSynthesizer() = default;
StreamingSynthesizer::StreamingSynthesizer(StreamingSynthesizer&&) noexcept = default;

void StreamingSynthesizer::push(std::span<const double> frame) {
  State& s = *state_;
  if (s.finished) fail("stream: a frame after the end");
  if (Eigen::Index(frame.size()) != s.mapper.audio_dim)
    fail("stream: a frame of {} values, the model expects {}", frame.size(), s.mapper.audio_dim);
  for (double v : frame)
    if (!std::isfinite(v)) fail("stream: frame {} has a non-finite value", s.frames_in);
  s.audio.push(frame.data());
  ++s.frames_in;
  if (!s.viterbi) {
    if (s.frames_in <= s.lag) return;  // still filling the first lag
    // The first frame is decidable: the frames so far as one batch, then one at a time.
    s.viterbi.emplace(s.cache->audio_chain, s.mixtures(), Eigen::Index(s.lag) + 1);
    s.add_log_joints(0, s.frames_in);
  } else {
    s.add_log_joints(s.frames_in - 1 - s.first, 1);
  }
  s.decide(1);
}

void StreamingSynthesizer::finish() {
  State& s = *state_;
  if (s.finished) return;
  s.finished = true;
  if (s.frames_in == 0) return;
  if (!s.viterbi) {
    // Nothing decided: the whole utterance at once, as offline synthesis does it.
    SynthesisReport report;
    const RowMatrix visual = s.mapper.synthesize(s.audio.view(0, s.frames_in), &report);
    s.hmmi_iterations += report.hmmi_iterations;
    s.hmmi_windows += refines(s.mapper.method);
    s.emit(visual, visual.rows());
    s.first = s.frames_in;
    return;
  }
  if (s.frames_in > s.first) s.decide(s.frames_in - s.first);
}

RowMatrix StreamingSynthesizer::take() {
  State& s = *state_;
  const Eigen::Index k = s.mapper.visual_dim;
  RowMatrix out = ConstRowMap(s.out.data(), Eigen::Index(s.out.size()) / k, k);
  s.out.clear();
  return out;
}

int StreamingSynthesizer::lag() const noexcept { return state_->lag; }
Eigen::Index StreamingSynthesizer::frames_in() const noexcept { return state_->frames_in; }
Eigen::Index StreamingSynthesizer::frames_out() const noexcept { return state_->frames_out; }
long StreamingSynthesizer::hmmi_iterations() const noexcept { return state_->hmmi_iterations; }
long StreamingSynthesizer::hmmi_windows() const noexcept { return state_->hmmi_windows; }

}  // namespace avmap::hmm
