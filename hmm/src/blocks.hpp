// Ranges of sequences and their frames, and the statistics blocks' ranges (baum_welch.hpp:
// statistics_blocks, assign_blocks).
#pragma once

#include "avmap/hmm/sequences.hpp"

#include <vector>

namespace avmap::hmm::detail {

// The sequences [first, last) of a set and their frames [frame_begin, frame_end).
struct SequenceRange {
  Eigen::Index first = 0, last = 0;
  Eigen::Index frame_begin = 0, frame_end = 0;
  Eigen::Index frames() const { return frame_end - frame_begin; }
};

inline SequenceRange whole(const SequenceSet& data) { return {0, data.size(), 0, data.total_frames()}; }

// The sequences of statistics blocks [first_block, last_block) (block b holds sequences [bounds[b], bounds[b + 1])).
inline SequenceRange sequences_of_blocks(const SequenceSet& data, const std::vector<Eigen::Index>& bounds, Eigen::Index first_block,
                                         Eigen::Index last_block) {
  SequenceRange r;
  r.first = bounds[std::size_t(first_block)];
  r.last = bounds[std::size_t(last_block)];
  r.frame_begin = r.first < data.size() ? data.offset(r.first) : data.total_frames();
  r.frame_end = r.last < data.size() ? data.offset(r.last) : data.total_frames();
  return r;
}

}  // namespace avmap::hmm::detail
