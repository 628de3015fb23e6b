#!/usr/bin/env bash
# Fault-free following on random course/world pairs (issue 15, PROTOCOL.md section 7):
# COURSES generated courses (families cycled: smooth, polygon, mixed) with WORLDS
# generated worlds each, `hansel run --fault none --seconds SECONDS` on every pair, one
# markdown row per run from the run's printed JSON, and the totals.
#
#   scripts/fault_free_random.sh GEN_SEED [COURSES] [WORLDS] [SECONDS] [OUT]
#       (defaults 20 2 120 /tmp/hansel-fault-free-random-GEN_SEED)
#
# Course i is pair i of a random campaign with generator seed GEN_SEED
# (`hansel gen course --gen-seed GEN_SEED --pair i`), its world 0 the pair's world and
# world j > 0 the world of pair i + 100000 j drawn for that course. Seeds 9000-9999 are
# reserved for the final report. Environment: HANSEL (default: target/release/hansel,
# built first), PROFILE (default tuned), JOBS (runs at a time, default 2).
set -euo pipefail
if [ $# -lt 1 ]; then
    sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
fi
seed=$1
courses=${2:-20}
worlds=${3:-2}
seconds=${4:-120}
out=${5:-/tmp/hansel-fault-free-random-$seed}
profile=${PROFILE:-tuned}
jobs=${JOBS:-2}
root=$(cd "$(dirname "$0")/.." && pwd)
if [ -z "${HANSEL:-}" ]; then
    cargo build --release -q -p hansel --manifest-path "$root/Cargo.toml"
    HANSEL=${CARGO_TARGET_DIR:-$root/target}/release/hansel
fi
export HANSEL profile seconds out
mkdir -p "$out/gen"
for i in $(seq 0 $((courses - 1))); do
    c=$out/gen/course-$(printf %03d "$i").toml
    "$HANSEL" gen course --gen-seed "$seed" --pair "$i" --out "$c" > /dev/null
    for j in $(seq 0 $((worlds - 1))); do
        w=$out/gen/world-$(printf %03d "$i")-$j.toml
        "$HANSEL" gen world --gen-seed "$seed" --pair $((i + 100000 * j)) --course "$c" --out "$w" > /dev/null
        echo "$i $j"
    done
done > "$out/runs.txt"
one() {
    local i j tag
    i=$1
    j=$2
    tag=$(printf %03d "$i")-$j
    "$HANSEL" run --course "$out/gen/course-$(printf %03d "$i").toml" --world "$out/gen/world-$tag.toml" \
        --profile "$profile" --fault none --seconds "$seconds" --out "$out/run-$tag" | tail -1 > "$out/run-$tag.json"
}
export -f one
xargs -P "$jobs" -n 2 bash -c 'one "$0" "$1"' < "$out/runs.txt"
num() { sed -n "s/.*\"$1\":\([-0-9.e]*\).*/\1/p"; }
echo "| pair | family | world | floor | laps | line losses | collisions | mean speed m/s | error mean / max m |"
echo "|---|---|---|---|---|---|---|---|---|"
total_loss=0
total_coll=0
min_laps=
while read -r i j; do
    tag=$(printf %03d "$i")-$j
    s=$(cat "$out/run-$tag.json")
    family=$(sed -n 's/.*--family \([a-z]*\).*/\1/p' "$out/gen/course-$(printf %03d "$i").toml" | head -1)
    floor=$(sed -n 's/^material = "\(.*\)"/\1/p' "$out/gen/world-$tag.toml")
    err=$(echo "$s" | sed 's/.*"tracking_error_m":{\([^}]*\)}.*/\1/')
    laps=$(echo "$s" | num laps)
    loss=$(echo "$s" | num line_lost_events)
    coll=$(echo "$s" | num collisions)
    total_loss=$((total_loss + loss))
    total_coll=$((total_coll + coll))
    if [ -z "$min_laps" ] || awk "BEGIN{exit !($laps < $min_laps)}"; then min_laps=$laps; fi
    printf '| %03d | %s | %d | %s | %.2f | %d | %d | %.3f | %.3f / %.3f |\n' \
        "$i" "$family" "$j" "$floor" "$laps" "$loss" "$coll" \
        "$(echo "$s" | num mean_speed_mps)" "$(echo "{$err}" | num mean)" "$(echo "{$err}" | num max)"
done < "$out/runs.txt"
printf '\n%d runs of %s s (gen seed %s, profile %s): %d line losses, %d collisions, fewest laps %.2f\n' \
    "$(wc -l < "$out/runs.txt")" "$seconds" "$seed" "$profile" "$total_loss" "$total_coll" "$min_laps"
