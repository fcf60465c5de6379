#!/usr/bin/env bash
# The README's install command puts a working package where Debian's python3 looks:
# `cmake --install BUILD --component python` (here into a DESTDIR), then
# `python3 -c "from avmap import hmm"` from elsewhere, with nothing else on the path.
# Usage: test_install.sh BUILD_DIR PYTHON WORK_DIR
set -u
build=$1 python=$2 work=$3
rm -rf "$work" && mkdir -p "$work" || exit 1
DESTDIR="$work/root" cmake --install "$build" --component python > "$work/install.log" 2>&1 || { cat "$work/install.log"; exit 1; }
site=$(dirname "$(find "$work/root" -name __init__.py -path '*/avmap/*' | head -1)")
[ -n "$site" ] || { echo "FAIL: no avmap package installed"; cat "$work/install.log"; exit 1; }
cd / && PYTHONPATH=$(dirname "$site") "$python" -c "
from avmap import hmm
import numpy as np
m = hmm.GaussianHMM(n_components=2, n_iter=3, random_state=0).fit(np.random.RandomState(0).normal(size=(50, 2)))
from avmap import serve
assert all((serve.WEB / name).is_file() for name, _ in serve.ASSETS.values()), 'the live page is not installed'
print('ok: installed into', '$site', '- fitted', m.means_.shape, '- the live page beside it')" || { echo "FAIL: the installed package does not import"; exit 1; }
