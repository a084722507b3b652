#!/usr/bin/env bash
# Test accuracy of MiniRocket and MultiRocket-Hydra (ours and aeon's, same seeds) on the UCR
# data sets that ship inside the aeon wheel: GunPoint, ArrowHead, ItalyPowerDemand. They are
# copied from the installed aeon package into a temporary folder (never into the repository),
# then `cargo bench -p proprio-models --bench ucr` reads them.
#
#   PYTHON=/path/to/python scripts/ucr_accuracy.sh [NAME ...]
#
# PYTHON (default python3) must have aeon (and torch for aeon's MultiRocket-Hydra):
# `pip install aeon==1.6.0 torch==2.15.0`. PROPRIO_UCR_SEEDS (default 0,1,2,3,4) and
# PROPRIO_AEON=0 (skip aeon's side) pass through to the bench.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"
export PYTHON
names=("$@")
[ ${#names[@]} -gt 0 ] || names=(GunPoint ArrowHead ItalyPowerDemand)
data="$("$PYTHON" -c 'import os, aeon; print(os.path.join(os.path.dirname(aeon.__file__), "datasets", "data"))')"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for n in "${names[@]}"; do
    mkdir -p "$tmp/$n"
    cp "$data/$n/${n}_TRAIN.ts" "$data/$n/${n}_TEST.ts" "$tmp/$n/"
done
PROPRIO_UCR_DIR="$tmp" cargo bench -p proprio-models --bench ucr
