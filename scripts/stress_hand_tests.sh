#!/usr/bin/env bash
# The hand's and the CLI's test binaries, ROUNDS times in a row (default 10), each binary run
# whole every round, while a second cargo build of the workspace runs beside them from scratch
# (its own target folder, rebuilt in a loop): issue 18's "10 runs in a row on a 2-core machine
# with a second build running beside it".
#
#   scripts/stress_hand_tests.sh [ROUNDS]
#
# Prints one line per binary and round (pass/FAIL, seconds, load average) and a summary; the
# logs of failed runs are kept in $STRESS_DIR (default: a temporary folder, printed). Exits 1 if
# any run failed. Set CARGO_TARGET_DIR to test a build other than ./target, STRESS_ONLY to a
# regular expression to run only the binaries whose names match it (e.g. `sdk_client|hand`).
set -euo pipefail
ROUNDS=${1:-10}
cd "$(dirname "$0")/.."
STRESS_DIR=${STRESS_DIR:-$(mktemp -d "${TMPDIR:-/tmp}/proprio-stress.XXXXXX")}
mkdir -p "$STRESS_DIR"
echo "logs in $STRESS_DIR"

# The test binaries of the three crates that drive a (virtual) hand, with the folder each runs in.
cargo test --no-run -p proprio -p proprio-hand -p proprio-virtual --message-format=json 2>/dev/null |
  jq -r 'select(.reason == "compiler-artifact" and .profile.test == true and .executable != null)
         | "\(.manifest_path | sub("/Cargo.toml$"; "")) \(.executable)"' >"$STRESS_DIR/bins"
if [ -n "${STRESS_ONLY:-}" ]; then
  grep -E "/($STRESS_ONLY)-[0-9a-f]+$" "$STRESS_DIR/bins" >"$STRESS_DIR/bins.only" || true
  mv "$STRESS_DIR/bins.only" "$STRESS_DIR/bins"
fi
[ -s "$STRESS_DIR/bins" ] || { echo "no test binaries built (or none matches STRESS_ONLY)" >&2; exit 2; }

# The second build: the whole workspace with its tests, from scratch, again and again.
second() {
  while true; do
    rm -rf "$STRESS_DIR/second-target"
    cargo build --workspace --tests --target-dir "$STRESS_DIR/second-target" -q >/dev/null 2>&1 || sleep 5
  done
}
setsid bash -c "$(declare -f second); STRESS_DIR='$STRESS_DIR' second" >/dev/null 2>&1 &
SECOND=$!
trap 'kill -- -$SECOND 2>/dev/null || true; rm -rf "$STRESS_DIR/second-target"' EXIT
sleep 20 # let the second build get going

failed=0
runs=0
for round in $(seq 1 "$ROUNDS"); do
  while read -r dir bin; do
    name=$(basename "$bin" | sed 's/-[0-9a-f]*$//')
    log="$STRESS_DIR/$name.$round.log"
    start=$(date +%s)
    if (cd "$dir" && "$bin" >"$log" 2>&1); then
      verdict=pass
      rm -f "$log"
    else
      verdict=FAIL
      failed=$((failed + 1))
    fi
    runs=$((runs + 1))
    printf 'round %2d  %-16s %s  %4d s  load %s\n' "$round" "$name" "$verdict" \
      $(($(date +%s) - start)) "$(cut -d' ' -f1-3 /proc/loadavg)"
  done <"$STRESS_DIR/bins"
done
echo "$runs runs, $failed failed ($ROUNDS rounds of $(wc -l <"$STRESS_DIR/bins") binaries, a second build beside)"
[ "$failed" -eq 0 ]
