#!/usr/bin/env bash
# The sim README's shape table ("Does shape reach the signals?"): for each seed pair, simulate the
# paper's eight objects (50 training and 10 test episodes per object, one shared plan), train a
# forest on each feature set (w = 100) and print its window / vote accuracy on the test set, then
# the means over the pairs.
#
#   scripts/shape_table.sh [PROPRIO_BINARY] [--config FILE]
#
# Defaults: target/release/proprio and the default hand. Runs in a temporary directory.
set -euo pipefail
bin=target/release/proprio
if [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; then bin=$1; shift; fi
[ -x "$bin" ] || { echo "shape_table.sh: no proprio binary at $bin (cargo build --release -p proprio)" >&2; exit 1; }
bin=$(realpath "$bin")
config=("$@")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# quiet unless it fails: then its output, and a non-zero exit
quiet() { "$@" > "$work/log" 2>&1 || { cat "$work/log" >&2; echo "shape_table.sh: failed: $*" >&2; exit 1; }; }
features=(torques torques,actions angles,torques angles,torques,actions)
declare -A win vote
for pair in 11/12 1/2 3/4 5/6; do
  s1=${pair%/*}; s2=${pair#*/}
  sim=(simulate --objects paper --steps 100 --sessions 2 --plans 1)
  quiet "$bin" "${sim[@]}" --episodes 50 --seed "$s1" "${config[@]}" --out "$work/train.parquet"
  quiet "$bin" "${sim[@]}" --episodes 10 --seed "$s2" "${config[@]}" --out "$work/test.parquet"
  for f in "${features[@]}"; do
    quiet "$bin" train --model rf --window 100 --features "$f" --data "$work/train.parquet" --out "$work/m.bin"
    "$bin" eval --json --model "$work/m.bin" --data "$work/test.parquet" > "$work/eval.json" 2> "$work/log" ||
      { cat "$work/log" >&2; echo "shape_table.sh: eval failed" >&2; exit 1; }
    read -r w v < <(python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); print(r["windows"]["accuracy"], r["episodes"]["vote_accuracy"])' "$work/eval.json")
    win[$f]+="$w "; vote[$f]+="$v "
    printf 'seeds %-5s %-22s %.3f / %.3f\n' "$pair" "$f" "$w" "$v"
  done
done
for f in "${features[@]}"; do
  python3 -c 'import sys; w=[float(x) for x in sys.argv[2].split()]; v=[float(x) for x in sys.argv[3].split()]; print("mean %-22s %.3f / %.3f" % (sys.argv[1], sum(w)/len(w), sum(v)/len(v)))' "$f" "${win[$f]}" "${vote[$f]}"
done
