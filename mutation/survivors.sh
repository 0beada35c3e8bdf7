#!/usr/bin/env bash
# Print each surviving mutant of a module (a name prefix, e.g. kb_expect.expectations.temporal) with the
# lines it changes. Run from mutation/work/ after mutmut run.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
py="$here/../.venv/bin/python"
"$py" "$here/score.py" --survivors | grep "^${1:-kb_expect}" | grep -v " .*[0-9] " |
while read -r name rest; do
    echo "== $name $rest"
    "$here/../.venv/bin/mutmut" show "$name" 2>&1 | grep -E '^[-+][^-+]' || true
done
