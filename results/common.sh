# Shared by the real-data result scripts (sourced): where the project, the
# data and the build are, and the feature cache they all use.
#   AVMAP_DATA   data folder (default: ../shared/data beside the project)
#   AVMAP_BUILD  build folder (default: build/)
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
data=${AVMAP_DATA:-$root/../shared/data}
build=${AVMAP_BUILD:-$root/build}
avmap=$build/apps/avmap
cache=$build/feature-cache
[[ -x $avmap ]] || { echo "results: $avmap not built; run scripts/build.sh native" >&2; exit 1; }
[[ -d $data/stem-e2va ]] || { echo "results: no STEM-E2VA corpus under $data (set AVMAP_DATA)" >&2; exit 1; }
