#!/usr/bin/env bash
# Regenerates results/hardening/README.md's table: each crafted input of
# tests/cli/hostile_cases.txt (issue 10, D1–D11) against the release build,
# with its exit status, wall time, peak resident memory and the one line it
# printed. Usage: results/hardening/run.sh   (after scripts/build.sh native)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
root=$(cd "$here/../.." && pwd)
avmap=${AVMAP_BUILD:-$root/build}/apps/avmap
[[ -x $avmap ]] || { echo "hardening: $avmap not built; run scripts/build.sh native" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
/usr/bin/python3 "$root/tests/cli/make_hostile.py"
{
  echo "| case | exit | seconds | peak RSS (MB) | message |"
  echo "|---|---|---|---|---|"
  while IFS='|' read -r name message output arguments; do
    [[ -z $name || $name == \#* ]] && continue
    read -r -a args <<< "$arguments"
    set +e
    /usr/bin/time -f "%e %M" -o time.txt timeout 60 "$avmap" "${args[@]}" > /dev/null 2> err.txt
    status=$?
    set -e
    read -r seconds kilobytes < <(tail -1 time.txt)
    printf '| %s | %s | %s | %d | `%s` |\n' "$name" "$status" "$seconds" $((kilobytes / 1024)) "$(tail -1 err.txt | sed 's/|/\\|/g')"
  done < "$root/tests/cli/hostile_cases.txt"
} > table.md
{
  sed -n '1,/^<!-- table -->$/p' "$here/README.md"
  cat table.md
  sed -n '/^<!-- end of table -->$/,$p' "$here/README.md"
} > "$dest/README.md.new"
mv "$dest/README.md.new" "$dest/README.md"
echo "hardening: wrote $dest/README.md"
