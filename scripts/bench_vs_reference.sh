#!/usr/bin/env bash
# hansel's tick and the Python + OpenCV reference tick (shared/reference/), side by side
# on the same frames, in one run, and the table of docs/performance.md.
#
#   scripts/bench_vs_reference.sh [--passes P] [--clock wall|cpu] [--profile NAME]
#
# Both sides: every frame decoded into memory first, 1 warm-up pass + P timed passes
# over the frames in order, fresh state every pass, one thread (the reference with
# cv2.setNumThreads(1) and OPENBLAS_NUM_THREADS=1, as its bench.py's first setting).
# Median and p95 per stage over all timed ticks; the total is timed around the whole
# tick. --clock cpu times both with the thread's CPU clock (hansel:
# CLOCK_THREAD_CPUTIME_ID; the reference: time.thread_time_ns in place of
# time.perf_counter_ns), so that time spent preempted on a shared machine is not
# counted; wall (the default) is what the reference's bench.py measures.
#
# Needs: cargo; python3 with opencv-python-headless and numpy ($PYTHON, default
# /tmp/ref/bin/python as the reference's README sets it up:
#   python3 -m venv /tmp/ref && /tmp/ref/bin/pip install opencv-python-headless numpy).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
shared=${HANSEL_SHARED_DIR:-$here/../shared}
frames=$shared/data/tick-sequence
ref=$shared/reference
passes=5
clock=wall
profile=tuned
while [ $# -gt 0 ]; do
  case $1 in
    --passes) passes=$2; shift 2 ;;
    --clock) clock=$2; shift 2 ;;
    --profile) profile=$2; shift 2 ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done
PYTHON=${PYTHON:-/tmp/ref/bin/python}
[ -d "$frames" ] || { echo "no $frames" >&2; exit 1; }
[ -f "$ref/tick.py" ] || { echo "no $ref/tick.py" >&2; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

(cd "$here" && cargo build --release -q -p hansel)
"${CARGO_TARGET_DIR:-$here/target}/release/hansel" bench tick --tum "$frames" --passes "$passes" \
  --profile "$profile" --clock "$clock" --json > "$out/hansel.json"

OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 \
"$PYTHON" - "$ref" "$frames" "$passes" "$clock" > "$out/ref.json" <<'PY'
import json, sys, time
ref, frames_dir, passes, clock = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
sys.path.insert(0, ref)
if clock == "cpu":
    time.perf_counter_ns = time.thread_time_ns    # tick.py reads time.perf_counter_ns()
import cv2, numpy as np
import bench
from tick import STAGES, Params
cv2.setNumThreads(1)
meta, frames, _, K = bench.load(frames_dir)
w, h = meta["width"], meta["height"]
bench.run_pass(frames, K, w, h)                   # warm-up
acc = {s: [] for s in STAGES + ("total",)}
for _ in range(passes):
    times, _ = bench.run_pass(frames, K, w, h)
    for k in acc:
        acc[k] += times[k]
every = Params().plane_every
fit = np.asarray([i % every == 0 for _ in range(passes) for i in range(len(frames))])
fl = np.asarray(acc["floor_model"])
table = {k: bench.summarize(v) for k, v in acc.items()}
table["floor_fit"] = bench.summarize(fl[fit])
table["floor_nofit"] = bench.summarize(fl[~fit])
json.dump({"opencv": cv2.__version__, "numpy": np.__version__,
           "stages": {k: {"median_ms": m, "p95_ms": p} for k, (m, p) in table.items()}},
          sys.stdout)
PY

python3 - "$out/hansel.json" "$out/ref.json" "$passes" "$clock" "$profile" <<'PY'
import json, sys
h = json.load(open(sys.argv[1]))["stages"]
r = json.load(open(sys.argv[2]))
passes, clock, profile = sys.argv[3:6]
rows = [("hsv_masks", "hsv+masks"), ("floor_model", "floor model (incl. plane fit)"),
        ("floor_fit", "- ticks with plane fit (1/3)"), ("floor_nofit", "- ticks without"),
        ("components_pd", "components+PD"), ("obstacles", "obstacles"), ("vo", "VO"),
        ("total", "**whole tick**")]
print(f"hansel (profile {profile}) vs reference (Python + OpenCV {r['opencv']}, NumPy "
      f"{r['numpy']}, 1 thread): ms, median / p95 over {passes} x 60 ticks, {clock} clock\n")
print("| stage | hansel median / p95 | reference median / p95 | speed-up (medians) |")
print("|---|---|---|---|")
for k, label in rows:
    a, b = h[k], r["stages"][k]
    print(f"| {label} | {a['median_ms']:.3f} / {a['p95_ms']:.3f} | "
          f"{b['median_ms']:.2f} / {b['p95_ms']:.2f} | {b['median_ms'] / a['median_ms']:.1f}x |")
PY
