#!/bin/sh
# The command that made examples/tune/<law>/ (the same budget for every law: 48 trials x 500 scenarios,
# batches of 8; certificate on 18,445 fresh scenarios):
#   sh examples/tune/run_all.sh
set -e
cd "$(dirname "$0")"
for law in ftsmc pid smc ntsmc sta; do
    ftsmc tune "$law.toml" --out "$law" --trials 48 --threads 2 --no-progress
done
