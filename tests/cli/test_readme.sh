#!/usr/bin/env bash
# The README walked top to bottom (issue 24): every ```sh and ```python block
# runs as written, in order, in one scratch folder where DATA is a link to
# the data folder, with the avmap under test first on PATH and the package
# under test on PYTHONPATH. A block marked `<!-- not run: REASON -->` on the
# line before it is listed with its reason instead (the two commands
# themselves, a microphone, a cluster). A block fails when any of its
# commands fails (bash -e -o pipefail; python3 as Debian's). The shell blocks
# are one session: what one exports holds for the next.
# Usage: test_readme.sh AVMAP_BINARY WORK_DIR DATA_DIR README PYTHONPATH
set -u
avmap=$1
work=$2
data=$3
readme=$4
python_path=$5
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
enter_corpus_work "$data" "$work"
ln -s "$data" DATA
export PATH="$(dirname "$avmap"):/usr/bin:$PATH" PYTHONPATH="$python_path"
command -v avmap | grep -qx "$avmap" || { failed "avmap on PATH is $(command -v avmap), not $avmap"; finish; exit 1; }

/usr/bin/python3 - "$readme" <<'PY'
import os, re, sys
lines = open(sys.argv[1]).read().split("\n")
os.makedirs("blocks", exist_ok=True)
index, i, n = [], 0, 0
while i < len(lines):
    m = re.match(r"^```(sh|python)\s*$", lines[i])
    if not m:
        i += 1
        continue
    kind, start = m.group(1), i
    j = i + 1
    while not lines[j].startswith("```"):
        j += 1
    body = "\n".join(lines[i + 1:j]) + "\n"
    marker = re.match(r"^<!-- not run: (.*) -->$", lines[start - 1]) if start > 0 else None
    n += 1
    name = f"{n:02d}.{ 'sh' if kind == 'sh' else 'py' }"
    open(os.path.join("blocks", name), "w").write(body)
    first = next((l.strip() for l in lines[i + 1:j] if l.strip() and not l.strip().startswith("#")), "")
    index.append("\x1f".join([name, str(start + 1), marker.group(1) if marker else "", first[:90]]))
    i = j + 1
open("blocks/index.txt", "w").write("\n".join(index) + "\n")
PY

export -p > session.env
runnable=0
skipped=0
while IFS=$'\x1f' read -r name line reason first; do
  [ -z "$name" ] && continue
  if [ -n "$reason" ]; then
    echo "not run: README line $line ($first): $reason"
    skipped=$((skipped + 1))
    continue
  fi
  runnable=$((runnable + 1))
  start=$(date +%s%N)
  # One shell session walked through: what a block exports (OpenMPI's root variables, say) holds for the next ones.
  if [[ $name == *.sh ]]; then
    { echo 'set -e -o pipefail; source ./session.env'; cat "blocks/$name"; echo 'export -p > ./session.env'; } > "blocks/$name.run"
    timeout 600 bash "blocks/$name.run" < /dev/null > "blocks/$name.log" 2>&1
  else
    timeout 600 bash -c 'source ./session.env && exec /usr/bin/python3 "$0"' "blocks/$name" < /dev/null > "blocks/$name.log" 2>&1
  fi
  status=$?
  ms=$(( ($(date +%s%N) - start) / 1000000 ))
  seconds="$((ms / 1000)).$(( ms % 1000 / 100 ))"
  if [ $status -eq 0 ]; then
    pass "README line $line ($first) in $seconds s"
  else
    failed "README line $line ($first): exit status $status"; tail -20 "blocks/$name.log"
  fi
done < blocks/index.txt
echo "$runnable blocks run, $skipped not run (each with its reason above)"
[ "$runnable" -ge 12 ] || failed "only $runnable runnable blocks found in $readme"
finish
