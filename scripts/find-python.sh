#!/usr/bin/env bash
# Prints the path of a Python interpreter of version X.Y (e.g. 3.10), or fails with one line.
# Looks on PATH (pythonX.Y), then in pyenv (`pyenv prefix`, then $PYENV_ROOT or ~/.pyenv/versions/X.Y.*),
# and accepts a candidate only if it runs and reports that version (a pyenv shim of an inactive
# version exists on PATH but does not run).
set -euo pipefail
want=${1:?usage: scripts/find-python.sh X.Y}

is_version() {
    [ -x "$1" ] && [ "$("$1" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)" = "$want" ]
}

candidates=()
if p=$(command -v "python$want" 2>/dev/null); then candidates+=("$p"); fi
if command -v pyenv >/dev/null 2>&1; then
    while read -r prefix; do
        [ -n "$prefix" ] && candidates+=("$prefix/bin/python$want")
    done < <(pyenv prefix "$want" 2>/dev/null | tr ':' '\n' || true)
fi
root=${PYENV_ROOT:-$HOME/.pyenv}
# The newest patch release first (3.10.13 before 3.10.9).
while read -r dir; do
    [ -n "$dir" ] && candidates+=("$dir/bin/python$want")
done < <(ls -d "$root/versions/$want".* 2>/dev/null | sort -t. -k3,3nr || true)

for c in "${candidates[@]}"; do
    if is_version "$c"; then
        echo "$c"
        exit 0
    fi
done
echo "Python $want not found (PATH python$want, pyenv $root/versions/$want.*): install it, e.g. 'pyenv install $want'" >&2
exit 1
