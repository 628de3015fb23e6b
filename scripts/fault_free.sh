#!/usr/bin/env bash
# The fault-free closed-loop table of issue 5 (README, "Closed loop without faults"):
# every course in both worlds, for each profile, `hansel run --seconds 150`, one
# markdown row per run from the run's summary and its events.jsonl.
#
#   scripts/fault_free.sh [OUT_DIR] [PROFILES...]     (default /tmp/hansel-fault-free, tuned paper)
#
# Uses $HANSEL (default: target/release/hansel, built first with cargo build --release).
set -euo pipefail
out=${1:-/tmp/hansel-fault-free}
shift || true
profiles=${*:-tuned paper}
root=$(cd "$(dirname "$0")/.." && pwd)
if [ -z "${HANSEL:-}" ]; then
    cargo build --release -q -p hansel --manifest-path "$root/Cargo.toml"
    HANSEL=${CARGO_TARGET_DIR:-$root/target}/release/hansel
fi
num() { sed -n "s/.*\"$1\":\([-0-9.e]*\).*/\1/p"; }
echo "| course | world | profile | laps | mean speed m/s | error mean / max m | LineLost | collisions | avoid / pivots |"
echo "|---|---|---|---|---|---|---|---|---|"
for profile in $profiles; do
    for course in oval arrows triangle; do
        for world in office factory_hall; do
            dir=$out/${course}_${world}_${profile}
            s=$("$HANSEL" run --course "$course" --world "$world" --profile "$profile" --seconds 150 --out "$dir" | tail -1)
            err=$(echo "$s" | sed 's/.*"tracking_error_m":{\([^}]*\)}.*/\1/')
            avoid=$(grep -c '"event":"avoid_started"' "$dir/events.jsonl" || true)
            pivots=$(grep '"event":"avoid_started"' "$dir/events.jsonl" | grep -c '"pivot":true' || true)
            printf '| %s | %s | %s | %.2f | %.3f | %.3f / %.3f | %d | %d | %d / %d |\n' \
                "$course" "$world" "$profile" \
                "$(echo "$s" | num laps)" "$(echo "$s" | num mean_speed_mps)" \
                "$(echo "{$err}" | num mean)" "$(echo "{$err}" | num max)" \
                "$(echo "$s" | num line_lost_events)" "$(echo "$s" | num collisions)" \
                "$avoid" "$pivots"
        done
    done
done
