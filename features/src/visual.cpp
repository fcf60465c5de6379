#include "avmap/features/visual.hpp"

#include "avmap/kernels/error.hpp"

namespace avmap::features {

RowMatrix articulators(ConstRowMatrixRef positions, std::span<const ArticulatorDefinition> definitions) {
  RowMatrix out(positions.rows(), Eigen::Index(definitions.size()));
  for (std::size_t i = 0; i < definitions.size(); ++i) {
    const auto& d = definitions[i];
    if (d.plus < 0 || d.minus < 0 || d.plus >= positions.cols() || d.minus >= positions.cols())
      fail("articulators: {} uses columns {} and {} of {}", d.name, d.plus, d.minus, positions.cols());
    out.col(Eigen::Index(i)) = positions.col(d.plus) - positions.col(d.minus);
  }
  return out;
}

}  // namespace avmap::features
