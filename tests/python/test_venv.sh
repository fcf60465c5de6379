#!/usr/bin/env bash
# The Python package installs as a Python package (issue 25): into a fresh virtualenv (with Debian's numpy, no
# network) by `pip install --no-build-isolation ./python`, and as a wheel by `pip wheel`, which installs into a
# second virtualenv; each imports, says the project's version and fits from another folder. The extension is built
# in this build folder (AVMAP_BUILD_DIR), so that the test does not rebuild the libraries; without it pip configures
# build-python/ itself (the README's command).
# Usage: test_venv.sh SOURCE_DIR BUILD_DIR PYTHON VERSION WORK_DIR
set -u
source_dir=$1 build=$2 python=$3 version=$4 work=$5
source "$source_dir/tests/cli/lib.sh" || exit 1
rm -rf "$work" && mkdir -p "$work" || exit 1
check() {  # a virtualenv's python: imports from elsewhere, version, a fit
  (cd / && "$1" -c "
import avmap, numpy as np, sys
from avmap import hmm
assert avmap.__version__ == '$version', avmap.__version__
assert avmap.__file__.startswith(sys.prefix), avmap.__file__
m = hmm.GaussianHMM(n_components=2, n_iter=3, random_state=0).fit(np.random.RandomState(0).normal(size=(50, 2)))
from avmap import serve
assert all((serve.WEB / name).is_file() for name, _ in serve.ASSETS.values()), 'the live page is not in the wheel'
print('avmap', avmap.__version__, 'from', avmap.__file__, '- fitted', m.means_.shape)")
}
export AVMAP_BUILD_DIR=$build PIP_NO_INDEX=1 PIP_DISABLE_PIP_VERSION_CHECK=1
"$python" -m venv --system-site-packages "$work/venv" > "$work/venv.log" 2>&1 || { cat "$work/venv.log"; failed "python3 -m venv"; finish; exit 1; }
if "$work/venv/bin/pip" install --no-build-isolation "$source_dir/python" > "$work/install.log" 2>&1 && check "$work/venv/bin/python" > "$work/check.log" 2>&1; then
  pass "pip install --no-build-isolation ./python into a virtualenv: $(tail -1 "$work/check.log")"
else
  failed "pip install into a virtualenv"; tail -20 "$work/install.log" "$work/check.log"
fi
if "$work/venv/bin/pip" wheel --no-build-isolation --no-deps -w "$work/dist" "$source_dir/python" > "$work/wheel.log" 2>&1 &&
   wheel=$(ls "$work"/dist/avmap-"$version"-*.whl) && "$python" -m venv --system-site-packages "$work/venv2" > /dev/null 2>&1 &&
   "$work/venv2/bin/pip" install "$wheel" > "$work/install2.log" 2>&1 && check "$work/venv2/bin/python" > "$work/check2.log" 2>&1; then
  pass "pip wheel makes $(basename "$wheel"), which installs into another virtualenv and works"
else
  failed "pip wheel"; tail -20 "$work/wheel.log" "$work/install2.log" "$work/check2.log" 2> /dev/null
fi
rm -rf "$source_dir/python/build" "$source_dir"/python/*.egg-info
finish
