#!/usr/bin/env bash
# ctest peer_hmmlearn: the parity test against hmmlearn 0.3.3, Skipped (77) when the peer or scikit-learn is absent.
# Writes the worst relative difference of every case to WORK_DIR/parity.json.
# Usage: run_parity.sh PYTHON PACKAGE_DIR HMMLEARN_DIR TEST_DIR WORK_DIR
set -u
python=$1 package=$2 peer=$3 tests=$4 work=$5
[ -d "$peer/hmmlearn" ] || { echo "SKIPPED: no hmmlearn at $peer (the peers folder, ../shared/peers)"; exit 77; }
"$python" -c "import sklearn, scipy" 2> /dev/null || { echo "SKIPPED: scikit-learn is not installed (Debian: python3-sklearn)"; exit 77; }
mkdir -p "$work"
PYTHONPATH="$package:$peer" PARITY_REPORT="$work/parity.json" exec "$python" -m pytest -q -s -p no:cacheprovider "$tests"
