#!/usr/bin/env bash
# The live page (python3 -m avmap.serve) in Debian's chromium, headless, with
# a fake microphone playing a STEM-E2VA sentence: live_page.mjs drives the page
# (frames at the model's rate, a second client, a malformed message, Record, a
# dropped file, a corpus sentence with its measured lips), check_live.py compares what it drew with avmap stream at the same lag.
# Skipped (77) without the corpora, chromium, node, playwright-core
# (scripts/install-deps.sh --tests installs them) or aiohttp.
# Usage: test_live_page.sh AVMAP_BINARY WORK_DIR DATA_DIR PYTHONPATH
set -u
avmap=$1
work=$2
data=$3
pythonpath=$4
here=$(cd "$(dirname "$0")" && pwd)
source "$here/../cli/lib.sh" || exit 1
chromium=${CHROMIUM:-/usr/bin/chromium}
skip() { echo "SKIPPED: $1 (scripts/install-deps.sh --tests installs it)"; exit 77; }
[ -x "$chromium" ] || skip "no chromium at $chromium"
command -v node > /dev/null || skip "no node"
[ -f "$here/node_modules/playwright-core/package.json" ] || skip "no playwright-core in $here/node_modules"
/usr/bin/python3 -c "import aiohttp" 2> /dev/null || skip "no python3-aiohttp"
enter_corpus_work "$data" "$work"
stem=$data/stem-e2va
wav=$stem/wavfiles/CXYFNE14.wav
lag=6
"$avmap" -q train --stem-e2va "$stem" --utterance CXYFIA01,CXYFIJ02,CXYFMA03,CXYFMJ04,CXYFIS05,CXYFMS06,CXYFIA07,CXYFIJ08 \
  --features lda -N 6 --iterations 15 --method hmmi -o live.npz || { failed "training the model"; finish; exit 1; }
"$avmap" -q stream --model live.npz --input "$wav" --lag $lag -o reference.csv || { failed "avmap stream"; finish; exit 1; }

PYTHONPATH=$pythonpath /usr/bin/python3 -m avmap.serve --model live.npz --port 0 --stem-e2va "$stem" > serve.log 2>&1 &
server=$!
trap 'kill $server 2> /dev/null' EXIT
url=
for _ in $(seq 100); do
  url=$(grep -o 'http://127.0.0.1:[0-9]*/' serve.log | head -1)
  [ -n "$url" ] && break
  kill -0 $server 2> /dev/null || break
  sleep 0.1
done
[ -n "$url" ] || { failed "the server did not start"; cat serve.log; finish; exit 1; }
# The page's own port: curl as a stand-in for the first request.
curl -sf "$url" > /dev/null || { failed "the page is not served at $url"; finish; exit 1; }

if SENTENCE=DPMIA13 node "$here/live_page.mjs" "$url" "$wav" reference.csv . > page.log 2>&1; then pass "the page in chromium: $(grep -c '^ok' page.log) checks"
else failed "the page in chromium"; fi
cat page.log
if PYTHONPATH=$pythonpath /usr/bin/python3 "$here/check_live.py" "$avmap" live.npz "$wav" $lag . "$stem" DPMIA13 > check.log 2>&1; then pass "what the page drew is avmap stream's"
else failed "what the page drew"; fi
cat check.log
kill -0 $server 2> /dev/null && pass "the server is still running" || failed "the server died"
finish
