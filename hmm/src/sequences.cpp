#include "avmap/hmm/sequences.hpp"

#include "avmap/kernels/error.hpp"

#include <cmath>

namespace avmap::hmm {

SequenceSet::SequenceSet(RowMatrix frames, std::vector<Eigen::Index> lengths, std::string_view who) : lengths_(std::move(lengths)) {
  auto owned = std::make_shared<const RowMatrix>(std::move(frames));
  data_ = owned->data();
  rows_ = owned->rows();
  cols_ = owned->cols();
  owner_ = std::move(owned);
  check(who);
}

SequenceSet::SequenceSet(std::shared_ptr<const void> owner, const double* frames, Eigen::Index rows, Eigen::Index cols,
                         std::vector<Eigen::Index> lengths, std::string_view who)
    : owner_(std::move(owner)), data_(frames), rows_(rows), cols_(cols), lengths_(std::move(lengths)) {
  if (rows_ < 0 || cols_ < 0 || (rows_ * cols_ > 0 && data_ == nullptr)) fail("{}: {}×{} frames without data", who, rows_, cols_);
  check(who);
}

SequenceSet SequenceSet::slice(Eigen::Index first, Eigen::Index last) const {
  if (first < 0 || last > size() || first >= last) fail("SequenceSet: sequences [{}, {}) of {}", first, last, size());
  const Eigen::Index begin = offset(first), end = last == size() ? rows_ : offset(last);
  return SequenceSet(owner_, data_ + begin * cols_, end - begin, cols_,
                     std::vector<Eigen::Index>(lengths_.begin() + first, lengths_.begin() + last), "SequenceSet");
}

std::vector<Eigen::Index> sequence_offsets(const std::vector<Eigen::Index>& lengths, Eigen::Index rows, std::string_view who) {
  std::vector<Eigen::Index> offsets;
  offsets.reserve(lengths.size() + 1);
  Eigen::Index total = 0;
  for (std::size_t i = 0; i < lengths.size(); ++i) {
    if (lengths[i] < 1) fail("{}: sequence {} is empty (length {})", who, i, lengths[i]);
    // Checked against what is left, so that the sum cannot overflow.
    if (lengths[i] > rows - total)
      fail("{}: sequence {} has length {}, but only {} of the data's {} frames are left for it", who, i, lengths[i], rows - total, rows);
    offsets.push_back(total);
    total += lengths[i];
  }
  if (total != rows) fail("{}: sequence lengths sum to {} frames but the data has {}", who, total, rows);
  offsets.push_back(total);
  return offsets;
}

void SequenceSet::check(std::string_view who) {
  const ConstRowMap x = frames();
  if (lengths_.empty()) fail("{}: no sequences", who);
  if (x.cols() < 1) fail("{}: frames have no dimensions", who);
  offsets_ = sequence_offsets(lengths_, x.rows(), who);
  if (!x.allFinite()) {
    for (std::size_t i = 0; i < lengths_.size(); ++i)
      for (Eigen::Index t = 0; t < lengths_[i]; ++t)
        for (Eigen::Index c = 0; c < x.cols(); ++c)
          if (!std::isfinite(x(offsets_[i] + t, c)))
            fail("{}: sequence {}, frame {}, dimension {} is {}", who, i, t, c, x(offsets_[i] + t, c));
  }
}

SequenceSet SequenceSet::concatenate(const std::vector<RowMatrix>& sequences, std::string_view who) {
  if (sequences.empty()) fail("{}: no sequences", who);
  Eigen::Index total = 0;
  std::vector<Eigen::Index> lengths;
  for (std::size_t i = 0; i < sequences.size(); ++i) {
    if (sequences[i].cols() != sequences.front().cols())
      fail("{}: sequence {} has {} dimensions, the first {}", who, i, sequences[i].cols(), sequences.front().cols());
    total += sequences[i].rows();
    lengths.push_back(sequences[i].rows());
  }
  RowMatrix frames(total, sequences.front().cols());
  Eigen::Index offset = 0;
  for (const auto& s : sequences) {
    frames.middleRows(offset, s.rows()) = s;
    offset += s.rows();
  }
  return SequenceSet(std::move(frames), std::move(lengths), who);
}

Eigen::Index SequenceShard::total_frames() const noexcept {
  Eigen::Index frames = 0;
  for (Eigen::Index l : lengths) frames += l;
  return frames;
}

void SequenceShard::check(std::string_view who) const {
  if (lengths.empty()) fail("{}: no sequences", who);
  for (std::size_t s = 0; s < lengths.size(); ++s)
    if (lengths[s] < 1) fail("{}: sequence {} is empty (length {})", who, s, lengths[s]);
  if (first < 0 || held.size() > Eigen::Index(lengths.size()) - first)
    fail("{}: a shard of {} sequences from sequence {}, of {} in all", who, held.size(), first, lengths.size());
  for (Eigen::Index s = 0; s < held.size(); ++s)
    if (held.length(s) != lengths[std::size_t(first + s)])
      fail("{}: the shard's sequence {} (sequence {} of the set) has {} frames, the set's lengths say {}", who, s, first + s,
           held.length(s), lengths[std::size_t(first + s)]);
}

}  // namespace avmap::hmm
