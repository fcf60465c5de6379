// A set of variable-length observation sequences, stored as one T×d
// row-major frame matrix (all sequences one after the other) and lengths,
// the layout of hmmlearn's fit(X, lengths).
#pragma once

#include "avmap/kernels/linalg.hpp"

#include <string_view>
#include <vector>

namespace avmap::hmm {

class SequenceSet {
 public:
  SequenceSet() = default;
  // Throws avmap::Error, naming `who`, unless the lengths are all ≥ 1 and sum
  // to frames.rows(), and every value is finite (a NaN is reported with its
  // sequence, frame and dimension).
  SequenceSet(RowMatrix frames, std::vector<Eigen::Index> lengths, std::string_view who = "SequenceSet");
  // The sequences one after the other (all of the same width).
  static SequenceSet concatenate(const std::vector<RowMatrix>& sequences, std::string_view who = "SequenceSet");

  Eigen::Index size() const noexcept { return static_cast<Eigen::Index>(lengths_.size()); }
  Eigen::Index dim() const noexcept { return frames_.cols(); }
  Eigen::Index total_frames() const noexcept { return frames_.rows(); }
  Eigen::Index length(Eigen::Index i) const noexcept { return lengths_[static_cast<std::size_t>(i)]; }
  Eigen::Index offset(Eigen::Index i) const noexcept { return offsets_[static_cast<std::size_t>(i)]; }
  const std::vector<Eigen::Index>& lengths() const noexcept { return lengths_; }
  const RowMatrix& frames() const noexcept { return frames_; }
  Eigen::Block<const RowMatrix, Eigen::Dynamic, Eigen::Dynamic, true> sequence(Eigen::Index i) const { return frames_.middleRows(offset(i), length(i)); }

 private:
  RowMatrix frames_;
  std::vector<Eigen::Index> lengths_;
  std::vector<Eigen::Index> offsets_;
};

}  // namespace avmap::hmm
