// A set of variable-length observation sequences, stored as one T×d
// row-major frame matrix (all sequences one after the other) and lengths,
// the layout of hmmlearn's fit(X, lengths). The frames are read-only and may
// belong to someone else (a NumPy array, a mapped file): the set keeps their
// owner alive, and copies of the set share them.
#pragma once

#include "avmap/kernels/linalg.hpp"

#include <memory>
#include <string_view>
#include <vector>

namespace avmap::hmm {

// The first frame of each of `lengths`' sequences and, last, their sum (lengths.size() + 1 entries), once every
// length is ≥ 1 and they sum to `rows`; throws naming `who` otherwise (the sum is never overflowed).
std::vector<Eigen::Index> sequence_offsets(const std::vector<Eigen::Index>& lengths, Eigen::Index rows, std::string_view who);

class SequenceSet {
 public:
  SequenceSet() = default;
  // Throws avmap::Error, naming `who`, unless the lengths are all ≥ 1 and sum
  // to frames.rows(), and every value is finite (a NaN is reported with its
  // sequence, frame and dimension).
  SequenceSet(RowMatrix frames, std::vector<Eigen::Index> lengths, std::string_view who = "SequenceSet");
  // The same checks on rows×cols row-major frames at `frames` that `owner`
  // keeps alive (and unchanged) for as long as any copy of the set exists.
  SequenceSet(std::shared_ptr<const void> owner, const double* frames, Eigen::Index rows, Eigen::Index cols,
              std::vector<Eigen::Index> lengths, std::string_view who = "SequenceSet");
  // The sequences one after the other (all of the same width).
  static SequenceSet concatenate(const std::vector<RowMatrix>& sequences, std::string_view who = "SequenceSet");

  // Sequences [first, last) over the same frames (no copy); first < last.
  SequenceSet slice(Eigen::Index first, Eigen::Index last) const;

  Eigen::Index size() const noexcept { return static_cast<Eigen::Index>(lengths_.size()); }
  Eigen::Index dim() const noexcept { return cols_; }
  Eigen::Index total_frames() const noexcept { return rows_; }
  Eigen::Index length(Eigen::Index i) const noexcept { return lengths_[static_cast<std::size_t>(i)]; }
  Eigen::Index offset(Eigen::Index i) const noexcept { return offsets_[static_cast<std::size_t>(i)]; }
  const std::vector<Eigen::Index>& lengths() const noexcept { return lengths_; }
  ConstRowMap frames() const noexcept { return ConstRowMap(data_, rows_, cols_); }
  ConstRowMap sequence(Eigen::Index i) const noexcept { return ConstRowMap(data_ + offset(i) * cols_, length(i), cols_); }

 private:
  void check(std::string_view who);

  std::shared_ptr<const void> owner_;
  const double* data_ = nullptr;
  Eigen::Index rows_ = 0, cols_ = 0;
  std::vector<Eigen::Index> lengths_;
  std::vector<Eigen::Index> offsets_;
};

// One process's part of a sequence set spread over processes (MPI
// training on a corpus no node holds whole): every sequence's length, and
// the frames of sequences [first, first + held.size()) only; an empty
// `held` (no sequences) when the process holds none.
struct SequenceShard {
  SequenceSet held;
  std::vector<Eigen::Index> lengths;  // of every sequence of the set
  Eigen::Index first = 0;             // the set's index of held's sequence 0

  // The whole set, held (copies share its frames).
  static SequenceShard whole(const SequenceSet& data) { return {data, data.lengths(), 0}; }
  Eigen::Index total_frames() const noexcept;
  // Throws naming `who` unless `held` is sequences [first, first + held.size()) of `lengths`.
  void check(std::string_view who) const;
};

}  // namespace avmap::hmm
