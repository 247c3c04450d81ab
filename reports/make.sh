#!/bin/sh
# Regenerate the reports of the bundled cases (docs/reporting.md):
#   reports/schneider-completed/  cases/schneider/completed, compared with cases/schneider/manual.toml
#   reports/schneider/            cases/schneider (the published models only)
# Usage, from anywhere:  sh reports/make.sh      (SNOOP=... to use another snoop)
# snoop exits 1 when it found gross errors (both cases have some): that is success here.
cd "$(dirname "$0")/.." || exit 2
if [ -z "$SNOOP" ]; then
    if [ -x .venv/bin/snoop ]; then SNOOP=.venv/bin/snoop; else SNOOP=snoop; fi
fi
$SNOOP report --all --report reports --quiet
code=$?
[ "$code" -le 1 ] || exit "$code"
