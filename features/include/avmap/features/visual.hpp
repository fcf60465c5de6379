// Visual articulators (Fu et al. 2005 §IV-B; SPEC §2.2): each a difference
// of two position channels, e.g. mouth height MH = upper-lip − lower-lip
// vertical coordinate.
#pragma once

#include "avmap/kernels/linalg.hpp"

#include <span>
#include <string>

namespace avmap::features {

struct ArticulatorDefinition {
  std::string name;    // "MH", "MW", "CH"
  Eigen::Index plus;   // column of the position matrix
  Eigen::Index minus;  // value = x[plus] − x[minus]
};

// T × (number of definitions).
RowMatrix articulators(ConstRowMatrixRef positions, std::span<const ArticulatorDefinition> definitions);

}  // namespace avmap::features
