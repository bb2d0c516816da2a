#!/usr/bin/env bash
# Reruns the benchmarks behind docs/BENCHMARKS.md and the pages it links, writing every JSON report
# under docs/benchmarks/data/ (one file per run, named in the page that quotes it), plus
# <block>-run.json beside them: commit, load average before and after, start/end time, seconds.
#
#   scripts/bench.sh [--build DIR] [--out DIR] [--list] [BLOCK ...]
#
# With no BLOCK every block runs, in the order below: about 150 minutes on the 2-core build machine
# (each block says its own time). Build first (Release, the ci preset):
#   cmake --preset ci && cmake --build build -j2
# Each block is a shell function bench_<name>; a page that quotes a figure names the block and the
# JSON file. Owners of a benchmark add and update their own block (keep the time comment true).
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=$ROOT/build
OUT=$ROOT/docs/benchmarks/data
BLOCKS=(stipple foveation render-full-headline render-full render stream stream-acuity wall wall-volume wall-volume-pairs wall-delay faults adapt peer remote)

usage() {
  sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'
  echo "blocks: ${BLOCKS[*]}"
}

SELECTED=()
while [ $# -gt 0 ]; do
  case "$1" in
    --build) BUILD=$(cd "$2" && pwd); shift 2 ;;
    --out) mkdir -p "$2"; OUT=$(cd "$2" && pwd); shift 2 ;;
    --list) echo "${BLOCKS[*]}"; exit 0 ;;
    -h|--help) usage; exit 0 ;;
    -*) echo "bench.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *)
      found=0
      for b in "${BLOCKS[@]}"; do [ "$b" = "$1" ] && found=1; done
      [ $found = 1 ] || { echo "bench.sh: unknown block '$1' (blocks: ${BLOCKS[*]})" >&2; exit 2; }
      SELECTED+=("$1"); shift ;;
  esac
done
[ ${#SELECTED[@]} -gt 0 ] || SELECTED=("${BLOCKS[@]}")
mkdir -p "$OUT"
BIN=$BUILD/bin
# Large by-products (masks, dumps, images) go to scratch space, not into the repository.
# GAZECAST_BENCH_SCRATCH=DIR keeps them (the pages' images and plots are copied from there).
if [ -n "${GAZECAST_BENCH_SCRATCH:-}" ]; then
  SCRATCH=$GAZECAST_BENCH_SCRATCH
  mkdir -p "$SCRATCH"
else
  SCRATCH=$(mktemp -d "${TMPDIR:-/tmp}/gazecast-bench.XXXXXX")
  trap 'rm -rf "$SCRATCH"' EXIT
fi
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$SCRATCH/xdg}
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
MRI=/usr/share/mricron/templates

need() {
  for b in "$@"; do
    [ -x "$BIN/$b" ] || { echo "bench.sh: $BIN/$b is missing: cmake --build $BUILD -j2 --target $b" >&2; exit 2; }
  done
}

loadavg() { cut -d' ' -f1-3 /proc/loadavg; }

# publish_plot SRC NAME: a plot a page shows goes next to the page when the JSON goes into the
# repository's own data folder (the default --out), else next to the JSON, so a rerun into another
# folder leaves the working tree clean (each later block's run JSON records a dirty tree otherwise).
publish_plot() {
  if [ "$OUT" = "$ROOT/docs/benchmarks/data" ]; then cp "$1" "$ROOT/docs/benchmarks/$2" || true
  else cp "$1" "$OUT/$2" || true; fi
}

# run_block NAME: runs bench_NAME and writes NAME-run.json.
run_block() {
  local name=$1 start load0 t0 t1
  # The commit the binaries should have been built from: the tree as the block starts.
  local commit dirty
  commit=$(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo unknown)
  dirty=$(git -C "$ROOT" status --porcelain --untracked-files=no 2>/dev/null | grep -qv '^.. docs/benchmarks/data/' && echo true || echo false)
  start=$(date -u +%Y-%m-%dT%H:%M:%SZ)
  load0=$(loadavg)
  t0=$(date +%s)
  echo "== bench.sh: $name (load $load0, $start)"
  "bench_${name//-/_}"
  t1=$(date +%s)
  printf '{"block": "%s", "commit": "%s", "dirty_tree": %s, "started_utc": "%s", "ended_utc": "%s", "seconds": %d, "load_average_start": "%s", "load_average_end": "%s", "machine": "%s, %s logical cores"}\n' \
    "$name" "$commit" "$dirty" "$start" "$(date -u +%Y-%m-%dT%H:%M:%SZ)" $((t1 - t0)) "$load0" "$(loadavg)" \
    "$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')" "$(nproc)" > "$OUT/$name-run.json"
  echo "== bench.sh: $name done in $((t1 - t0)) s"
}

# --- stipple: docs/benchmarks/stipple.md. 50 s at high priority (load 7-8), 7 minutes at load 12-16 without it (3 gaussian seeds,
# 1 thread, previews, linear-mar, geisler-perry: the last is 40% of it).
bench_stipple() {
  need gazecast-stipple
  local s
  for s in 1 2 3; do
    "$BIN/gazecast-stipple" --width 1024 --height 1024 --seed $s --out "$SCRATCH/m$s.mask" \
      --stats "$OUT/stipple-seed$s.json" --quiet
  done
  "$BIN/gazecast-stipple" --width 1024 --height 1024 --threads 1 --out "$SCRATCH/m1t.mask" \
    --stats "$OUT/stipple-seed1-threads1.json" --quiet
  "$BIN/gazecast-stipple" --width 1024 --height 1024 --out "$SCRATCH/mp.mask" \
    --stats "$OUT/stipple-seed1-preview.json" --preview "$SCRATCH/preview" --quiet
  cmp "$SCRATCH/m1.mask" "$SCRATCH/m1t.mask" && echo "stipple: 1 and 2 threads wrote identical masks"
  cmp "$SCRATCH/m1.mask" "$SCRATCH/mp.mask" && echo "stipple: --preview changes no byte of the mask"
  for a in linear-mar geisler-perry; do
    "$BIN/gazecast-stipple" --width 1024 --height 1024 --acuity $a --out "$SCRATCH/m-$a.mask" \
      --stats "$OUT/stipple-$a.json" --quiet
  done
}

# --- foveation: the model's predicted rays (docs/ARCHITECTURE.md, stipple.md). Under a second.
bench_foveation() {
  need gazecast-foveation
  "$BIN/gazecast-foveation" --json "$OUT/foveation-thesis-monitor-1024.json" | grep -v "report JSON:" > "$OUT/foveation-thesis-monitor-1024.txt"
}

# --- render-full-headline: the dense raycaster's headline only (docs/BENCHMARKS.md): both
# accelerations on, then both off, 3 frames at 256^2, 512^2 and 1024^2. 18 s at high priority
# (333aa72, 2026-12-18, load 1.3-1.4; 17 s at ec7fbf3, load 1.3-2.2; 20 s at 0e46be4, load 1.3-1.8; 20 s at 34a2669, load 1.6-2.1; 25 s on a quiet machine at 2ffc766; 1024^2 without either
# acceleration: 1.7-2.4 s a frame).
bench_render_full_headline() {
  need gazecast-render
  "$BIN/gazecast-render" --volume synthetic:mandelbulb:256 --bench 3 --bench-sizes 256,512,1024 \
    --bench-json "$OUT/render-full-headline-on.json"
  "$BIN/gazecast-render" --volume synthetic:mandelbulb:256 --bench 3 --bench-sizes 256,512,1024 \
    --no-early-termination --no-skipping --bench-json "$OUT/render-full-headline-off.json"
}

# --- render-full: docs/benchmarks/render-full.md (dense raycaster, gazecast-render --bench).
# 52 s at high priority (ec7fbf3, 2026-12-18, load 2.2-3.9; 56 s at 0e46be4, load 1.8-5.4; 57 s at 34a2669, load 2.1-4.0; 73 s on a quiet machine at 2ffc766;
# 1024^2 with neither acceleration: 1.7-2.5 s a frame).
bench_render_full() {
  need gazecast-render
  "$BIN/gazecast-render" --volume synthetic:mandelbulb:256 --bench 10 --bench-all --bench-sizes 256,512 \
    --bench-json "$OUT/render-full-mandelbulb-256-512.json"
  "$BIN/gazecast-render" --volume synthetic:mandelbulb:256 --bench 5 --bench-all --bench-sizes 1024 \
    --bench-json "$OUT/render-full-mandelbulb-1024.json"
  if [ -f "$MRI/ch2.nii.gz" ]; then
    "$BIN/gazecast-render" --volume "$MRI/ch2.nii.gz" --bench 5 --bench-all --bench-sizes 512 \
      --bench-json "$OUT/render-full-mri-ch2-512.json"
  else
    echo "render-full: $MRI/ch2.nii.gz missing (Debian package mricron-data): MRI run skipped"
  fi
}

# --- render: docs/benchmarks/render.md (gazecast-bench render). Owner: the render engineer.
# The issue's command with gazes on the data (default) and uniform gazes (the thesis' protocol),
# then the same code with the session-2 settings (exact periphery, flat fovea density, steps
# from the fovea's edge) for the before/after comparison. Each 1024^2 run covers the three data
# sets (16 regular frames and 48 foveated frames per data set). Then issue 18's scaling target,
# short: 2048^2, Mandelbulb only, 4 configurations (building its mask, 4096^2 mask pixels and 186k
# rays, adds about 50 s when it is not cached). The whole block: 178 s at high priority (333aa72,
# 2026-12-18, the benchmark's scheduler group at nice -19, load 1.4-1.8, and 164 s in its repeat; 181 s on ec7fbf3, load 3.4-4.7; 193 s on 0e46be4, load 2.7-5.3; 201 s on 34a2669, 217 s on 0f16645, 230 s on db95da0); on the slower
# c187353 renderer the three 1024^2 runs alone took 410-413 s at load 10-14, 25-35 minutes at load
# 15 without high priority.
# Each data set row's samples_by_eccentricity (session 10) is deterministic: the census in
# docs/FOVEATED.md "Session 10: the rays" is the first line below with --frames 1 (the same cameras
# and gazes; about 5 minutes at load 3-6, dev/foveated/s10-census-*.json).
# Session 11's early termination beyond the fovea (docs/FOVEATED.md "Session 11: the rays"; the
# session-2 line above runs with it off, --coarse-termination-alpha -1, as session 2 had none):
# the pairs alternate A = off and B = on twice, `gazecast-bench render --resolution 1024x1024
# --cameras 2 --gazes 2 --frames 3 --no-plots --coarse-termination-alpha -1` (A) / `0.95` (B),
# about 35 s each at high priority, load 2.6-4.7 (dev/foveated/s11-coarse-term-{A,B}-{1,2}.json);
# the quality of both over the 16 configurations: the issue's command with --frames 1 --no-plots
# and the same two settings, about 85 s each (s11-quality16-{A,B}.json; deterministic). The
# section's other session-11 figures (s11-setup-*, s11-mid-*) came from a throw-away build that is
# not in the tree; their commands are in that section. Session 12's early termination in the
# fovea's outer band (1-2.5 deg, docs/FOVEATED.md "Session 12: the rays") is off in the session-2
# line too (--mid-termination-alpha -1).
bench_render() {
  need gazecast-bench
  "$BIN/gazecast-bench" render --resolution 1024x1024 --cameras 4 --gazes 4 --frames 3 \
    --json "$OUT/render-1024.json" --out-dir "$SCRATCH/render-1024"
  "$BIN/gazecast-bench" render --resolution 1024x1024 --cameras 4 --gazes 4 --frames 3 --gaze-on uniform \
    --json "$OUT/render-1024-uniform.json" --out-dir "$SCRATCH/render-1024-uniform"
  "$BIN/gazecast-bench" render --resolution 1024x1024 --cameras 4 --gazes 4 --frames 3 \
    --mar-samples 0 --density-floor 0.00392156862745098 --step-start-deg -1 --step-periphery-start-deg -1 \
    --coarse-termination-alpha -1 --mid-termination-alpha -1 --no-coarse-periphery \
    --json "$OUT/render-1024-session2.json" --out-dir "$SCRATCH/render-1024-session2"
  "$BIN/gazecast-bench" render --resolution 2048x2048 --volume synthetic:mandelbulb:256 --cameras 2 --gazes 2 \
    --frames 2 --json "$OUT/render-2048.json" --out-dir "$SCRATCH/render-2048"
}

# --- stream: docs/benchmarks/stream.md (gazecast-bench stream). Owner: the stream engineer.
# About 8-11 minutes at high priority (653 s on 2026-12-18 at 34a2669, CABAC, load 1.4-1.8; 638 s at 0f16645, load 1.3-5.7; 438 s at 97492b7, load 1.2-2.8; 490 s on 2026-12-17 at 8c3c51b, the scheduler group at
# nice -19; 550 s at c187353 with builds waiting): synthetic 60 frames (all six modes) ~20 s, rendered Mandelbulb
# and MRI ~1 min each, 1080p speed ~10 s, thesis wall ~6 min. About 30 minutes at load 10 without it (thesis wall ~12 min).
# Entropy coding: CABAC, EncoderConfig's default since session 8 (issue 14; runs before then were CAVLC,
# ultrafast's choice; `--cabac off` gives those streams again). The 1080p rows also time a one-thread decode.
bench_stream() {
  need gazecast-bench
  "$BIN/gazecast-bench" --log-level info stream --frames 60 --speed-frames 0 \
    --json "$OUT/stream-synthetic.json"
  "$BIN/gazecast-bench" --log-level info stream --content volume --volume-frames 12 --frames 180 --speed-frames 0 \
    --json "$OUT/stream-mandelbulb.json" --dump "$SCRATCH/stream-mandelbulb"
  "$BIN/gazecast-bench" --log-level info stream --content volume --content-volume "$MRI/ch2better.nii.gz" \
    --content-tf tissue --volume-frames 8 --frames 180 --speed-frames 0 --json "$OUT/stream-mri.json" \
    --dump "$SCRATCH/stream-mri"
  "$BIN/gazecast-bench" stream --frames 1 --modes low --speed-frames 300 --json "$OUT/stream-speed-1080p.json"
  "$BIN/gazecast-bench" --log-level warn stream --wall thesis --frames 60 --quality-every 10 --speed-frames 0 \
    --json "$OUT/stream-thesis-wall.json"
}

# --- stream-acuity: docs/benchmarks/stream.md, "Acuity maps and refinement" (issue 14), and the
# QP -> detail relation compiled into foveation (docs/ENCODER.md). Owner: the stream engineer.
# The thesis rows use regions centred on the gaze point (--thesis-region gaze, thesis 6.2.1); the
# acuity rows the bench's defaults (eccentric threshold, QP 29 floor within 2.5 deg); foveated-acuity
# with the foveation prefilter (issue 14, session 6), foveated-acuity-unfiltered the same maps without it.
# Thesis wall (10800x4096, 9 nodes) at 10 fps so a run stays short on 2 cores: about 9 minutes at high priority
# (472 s on 2026-12-18 at 34a2669, CABAC, nice -15, load 1.2-3.6; 471 s at 0f16645, load 1.2-1.4; 464 s at 97492b7, load 2.8-3.5; 535 s at 048d8c0 with the unfiltered rows, nice -15, load 4.5-7.5; 443 s on 2026-12-17 without them, quiet).
# CABAC (EncoderConfig's default since session 8; the 97492b7 and earlier runs were CAVLC): every stream
# is 9-69% smaller, the start-up IDR 4.4x; the same lines with `--cabac off` are in docs/benchmarks/stream.md, "Session 8".
bench_stream_acuity() {
  need gazecast-bench
  # qp-detail with CABAC, the encoder's default: the RMS table compiled into foveation
  # (QpDetailRelation::measured_default, checked against this file by
  # FoveationAcuityQp.DefaultRelationIsTheMeasuredOne) is this measurement since session 9 (the
  # CAVLC one before, dev/acuity/S8-qp_detail-cabac-off.json). Deterministic: ~11 s.
  "$BIN/gazecast-bench" --log-level warn qp-detail --cabac on --json "$OUT/qp_detail.json"
  "$BIN/gazecast-bench" --log-level warn stream --wall thesis --scenario walk --fps 10 --frames 10 --quality-every 3 \
    --modes low,medium,foveated,foveated-acuity,foveated-acuity-unfiltered --speed-frames 0 --thesis-region gaze --json "$OUT/stream-acuity-walk.json"
  "$BIN/gazecast-bench" --log-level warn stream --wall thesis --scenario walk-away --fps 10 --frames 21 --quality-every 10 \
    --modes low,foveated,foveated-acuity,foveated-acuity-unfiltered --speed-frames 0 --thesis-region gaze --json "$OUT/stream-acuity-walk-away.json"
  "$BIN/gazecast-bench" --log-level warn stream --wall thesis --scenario still --refine --fps 10 --frames 22 \
    --still-at 0.1 --still-for 2.1 --quality-every 11 --modes low,medium,foveated-acuity,foveated-acuity-unfiltered --speed-frames 0 --thesis-region gaze \
    --json "$OUT/stream-acuity-still.json"
  "$BIN/gazecast-bench" --log-level warn stream --wall thesis --content volume --content-scale 8 --volume-frames 3 \
    --fps 10 --frames 10 --quality-every 3 --modes low,medium,foveated,foveated-acuity,foveated-acuity-unfiltered --speed-frames 0 \
    --thesis-region gaze --json "$OUT/stream-acuity-volume.json"
  "$BIN/gazecast-bench" --log-level warn stream --wall thesis --content volume --content-scale 4 --volume-frames 3 \
    --scenario walk-away --fps 5 --frames 6 --quality-every 5 --modes low,medium,foveated,foveated-acuity,foveated-acuity-unfiltered \
    --speed-frames 0 --thesis-region gaze --json "$OUT/stream-acuity-volume-walk-away.json"
  # The 1920x1080 timing alone (foveated, medium, foveated-acuity with the prefilter): ~15 s.
  "$BIN/gazecast-bench" --log-level warn stream --frames 1 --modes low --speed-frames 120 \
    --json "$OUT/stream-acuity-speed.json"
}

# --- wall: docs/benchmarks/wall.md (gazecast-bench wall: server + mpirun wall on loopback).
# Owner: the wall/stream engineer. About 6 minutes (each 600-frame session ~15-25 s with start-up).
bench_wall() {
  need gazecast-bench gazecast-server gazecast-wall
  local r p
  for r in 1 2 3; do
    "$BIN/gazecast-bench" --log-level warn wall --nodes 4 --frames 600 --json "$OUT/wall-n4-run$r.json"
  done
  for p in 0.01 0.05 0.10; do
    "$BIN/gazecast-bench" --log-level warn wall --nodes 3 --frames 600 --loss $p --compare-no-nack \
      --json "$OUT/wall-loss$p.json"
  done
}

# --- wall-delay: docs/benchmarks/wall.md "Links with delay" (issue 17). Owner: the transport-security
# engineer. 3 nodes, gazecast-relay between server and wall: 5 % random and 5 % burst loss (mean
# burst 4 datagrams), 10/20/40 ms round trip, the default (40 ms) and the recommended reassembly
# deadline (nack delay + 2 round trips + a frame period: 60 ms at 20, 100 ms at 40), NACK alone
# and NACK + FEC; 300 frames each (20 runs), then the issue's two targets at 600 frames. About
# 4 minutes (205 s on a quiet machine).
bench_wall_delay() {
  need gazecast-bench gazecast-server gazecast-wall gazecast-relay
  local kind burst rtt d fec tag
  for kind in random burst; do
    burst=""; [ $kind = burst ] && burst="--burst 4"
    for rtt_d in 10:40 20:40 20:60 40:40 40:100; do
      rtt=${rtt_d%:*}; d=${rtt_d#*:}
      for fec in "" --fec; do
        tag=wall-delay-$kind-rtt$rtt-d$d${fec:+-fec}
        "$BIN/gazecast-bench" --log-level warn wall --nodes 3 --frames 300 --loss 0.05 $burst --rtt-ms $rtt \
          --deadline-ms $d $fec --json "$OUT/$tag.json" --plot "$SCRATCH/$tag.png"
      done
    done
  done
  "$BIN/gazecast-bench" --log-level warn wall --nodes 3 --frames 600 --loss 0.05 --rtt-ms 20 --fec \
    --json "$OUT/wall-delay-target-random-rtt20-fec.json" --plot "$SCRATCH/target-random.png"
  "$BIN/gazecast-bench" --log-level warn wall --nodes 3 --frames 600 --loss 0.05 --burst 4 --rtt-ms 40 \
    --deadline-ms 100 --fec --json "$OUT/wall-delay-target-burst-rtt40-d100-fec.json" --plot "$SCRATCH/target-burst.png"
}

# --- faults: docs/RELIABILITY.md's fault-suite and peer-fault tables. The fault suite's relay and
# peer-fault sessions (tests/client/test_wall_faults.cpp: 3 nodes, each impairment for 1.5 s of a
# 270-frame session; server killed and restarted, late wall, rank killed) with what each measured
# as test properties in gtest's JSON. About 90 s; the sessions are timing-bound, so run it alone.
bench_faults() {
  need test_wall_faults gazecast-server gazecast-wall gazecast-relay
  "$BIN/test_wall_faults" --gtest_output=json:"$OUT/faults.json" > "$OUT/faults.txt" 2>&1 ||
    echo "bench.sh: faults: some fault test failed (see faults.txt)" >&2
}

# --- adapt: docs/benchmarks/adapt.md (gazecast-bench adapt, issue 15). Owner: the adaptive-rendering
# engineer. Each run replays a shipped 30 s sequence at 512^2 in four modes (61 frames each) and
# keeps its per-frame CSV next to the JSON; the plots are copied next to the page (publish_plot). All four
# (Mandelbulb, high-frequency, MRI, Mandelbulb foveated at the Mandelbulb's T) take 140 s at high
# priority on a quiet machine (2026-12-17, 2ffc766, the gradient-texture raycaster: T, chosen from
# the run's own frames, falls with the renderer and the run time with it); 384 s at nice -15
# under load 7-10 with the renderer before it (ca4e47f), 15-25 minutes a run at normal priority.
# The noise-floor runs at the end add about 5 minutes, the busy-loop pair about 80 s more: 457 s
# for the block in all at high priority (0f16645, 2026-12-18, load 2.1-4.5; 505 s on db95da0). Since session 8
# each mode starts warm (gazecast-bench adapt primes the predictor at the first view, 3-5 untimed
# renders, `primed` in the JSON; `--no-prime` is the earlier cold start) and the combined predictor
# weighs KRLS and linear by their recent errors (`--predictor geometric` is the earlier plain mean);
# the CSVs gain geometric_ms, sys_idle_ms and sys_other_ms (the machine's idle and other CPU time
# during each frame). The block's commands are unchanged. Since session 9 (2ed163e) the predictive
# margin is median + 1.7 robust deviations of the last 40 log ratios (was 1.75 of 24; chosen by
# scripts/adapt_margin_replay.py on the logged runs, no timing) and the CSVs gain minor_faults and
# minor_faults_host (page faults in the frame's timed passes / the rest of its host work); commands
# unchanged: 492 s for the block at high priority (34a2669, 2026-12-18, load 2.3-5.1).
# Session 10: the four adapt runs and the three sequences' noise floors run under real-time
# scheduling (--realtime: SCHED_FIFO priority 1 with the 10% breather, every mode alike; the JSON's
# `scheduling` records it), chosen by the lead from adapt.md "Session 10"'s pairs: the noise floor
# of identical frames halves and the frames that lost a core to other processes disappear. ADAPT_FLAGS
# replaces the flag (ADAPT_FLAGS= runs them under normal scheduling); the LP_NUM_THREADS=1 and
# busy-loop noise floors stay under normal scheduling, the block's own comparison. 492 s for the
# block so (0e46be4, 2026-12-18 13:14-13:22 UTC, load 2.4-6.0). Session 11: commands unchanged; the
# controller's defaults changed (drop margin 1.1, start aim 0.92 T, the margin's aim at most 0.95 T,
# the mask / resolution steps sample finer as far as the measured work supports; adapt.md "Session
# 11"); the JSONs gain start_aim and max_aim; a run takes 40-50 s under --realtime. 438 s for the block
# (333aa72, 2026-12-18 18:07-18:15 UTC, load 1.8-2.4, and 439 s in its repeat; 514 s on ec7fbf3, load 2.1-7.0; the four adapt runs 29-40 s each).
bench_adapt() {
  need gazecast-bench
  local s t
  for s in mandelbulb highfreq mri; do
    "$BIN/gazecast-bench" adapt --resolution 512x512 --sequence "$ROOT/renderer/sequences/$s.seq" ${ADAPT_FLAGS---realtime} \
      --json "$OUT/adapt-$s.json" --out-dir "$SCRATCH/adapt-$s"
    publish_plot "$SCRATCH/adapt-$s/frame_times.png" "adapt-$s.png"
    cp "$SCRATCH/adapt-$s/frames.csv" "$OUT/adapt-$s-frames.csv"
  done
  t=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['target_ms'])" "$OUT/adapt-mandelbulb.json")
  "$BIN/gazecast-bench" adapt --resolution 512x512 --foveated --target-ms "$t" ${ADAPT_FLAGS---realtime} \
    --json "$OUT/adapt-mandelbulb-foveated.json" --out-dir "$SCRATCH/adapt-mandelbulb-foveated"
  publish_plot "$SCRATCH/adapt-mandelbulb-foveated/frame_times.png" "adapt-mandelbulb-foveated.png"
  cp "$SCRATCH/adapt-mandelbulb-foveated/frames.csv" "$OUT/adapt-mandelbulb-foveated-frames.csv"
  # The noise floor (adapt.md "Noise and model error"): one fixed frame 40 times and three
  # no-adaption passes over each sequence, lavapipe's default threads (one per core); the
  # Mandelbulb's again with LP_NUM_THREADS=1. About 5 minutes of the block's time at load 5-8
  # (2026-12-18); the one-thread run is the longest (90 s).
  for s in mandelbulb highfreq mri; do
    "$BIN/gazecast-bench" adapt --noise-floor --resolution 512x512 --sequence "$ROOT/renderer/sequences/$s.seq" ${ADAPT_FLAGS---realtime} \
      --json "$OUT/adapt-noise-$s.json"
  done
  LP_NUM_THREADS=1 "$BIN/gazecast-bench" adapt --noise-floor --resolution 512x512 \
    --sequence "$ROOT/renderer/sequences/mandelbulb.seq" --json "$OUT/adapt-noise-mandelbulb-lp1.json"
  # The idle-core test (adapt.md "Where the noise comes from"): the Mandelbulb's noise floor with
  # two nice-19 busy loops that only fill the cores' idle time (so neither vCPU ever idles), then
  # once more without them; on a quiet machine a lower sd with the loops points at the idle cores.
  # About 80 s.
  local spin=() p rc=0
  for p in 1 2; do nice -n 19 bash -c 'while :; do :; done' & spin+=($!); done
  "$BIN/gazecast-bench" adapt --noise-floor --resolution 512x512 \
    --sequence "$ROOT/renderer/sequences/mandelbulb.seq" --json "$OUT/adapt-noise-mandelbulb-busy.json" || rc=$?
  kill "${spin[@]}"
  wait "${spin[@]}" 2>/dev/null || true
  [ "$rc" -eq 0 ] || return "$rc"
  "$BIN/gazecast-bench" adapt --noise-floor --resolution 512x512 \
    --sequence "$ROOT/renderer/sequences/mandelbulb.seq" --json "$OUT/adapt-noise-mandelbulb-again.json"
}

# --- peer: docs/benchmarks/peers.md (gazecast-bench peer, issue 19). Owner: the dense-raycaster
# engineer. gazecast dense and foveated beside VTK's fixed-point CPU and OpenGL (llvmpipe under
# its own Xvfb) ray casters, 1024^2, 3 frames each after a warm-up, interleaved; needs
# python3-vtk9. About 1.5 minutes for both volumes at high priority (58 s at 333aa72, load 2.2-2.4; 71 s at ec7fbf3, load 5.2-5.8; 64 s at 0e46be4, load 3.6-4.2; 70 s at 34a2669, load 3.6-4.4; 76 s at 0f16645, load 4.7-6.1; 75 s at db95da0, load 3.1-3.3; 70 s on a quiet machine at
# baea51a, 78 s at 2ffc766, 84-91 s at load 4-14 on c187353's renderer; the scheduler group at nice
# -19), 12-15 minutes each at load 16-17 without it (VTK's GPU mapper on llvmpipe is the slowest:
# ~3.1-3.9 s a frame at high priority, 50-75 s at load 17).
bench_peer() {
  need gazecast-bench
  local v
  for v in "$MRI/ch2better.nii.gz" synthetic:mandelbulb:256; do
    local name=mandelbulb
    [ "$v" = "$MRI/ch2better.nii.gz" ] && name=ch2better
    "$BIN/gazecast-bench" peer --volume "$v" --resolution 1024x1024 --frames 3 \
      --json "$OUT/peer-$name-1024.json" --out-dir "$SCRATCH/peer-$name"
  done
}

# --- wall-volume: docs/benchmarks/wall.md "Rendered content" (issue 12: the server's ranks render the
# MRI with the raycaster, LP_NUM_THREADS=1 per process). About 3 minutes on a quiet machine: default
# wall K = 2 vs 1, --mode high vs foveated, the thesis wall at 1/8 node size K = 2 vs 1. 120 frames
# (36 on the thesis wall) so the first two frames' start-up (40-65 ms: first decode, first swap
# round) are under the 5% a p95 looks past; with 30 frames they were the p95.
bench_wall_volume() {
  need gazecast-bench gazecast-server gazecast-wall
  local mri=$MRI/ch2better.nii.gz
  LP_NUM_THREADS=1 "$BIN/gazecast-bench" --log-level warn wall --nodes 4 --frames 120 --content volume --volume "$mri" \
    --tf tissue --server-ranks 2 --compare-server-ranks 1 --json "$OUT/wall-volume-n4-k2-vs-k1.json"
  LP_NUM_THREADS=1 "$BIN/gazecast-bench" --log-level warn wall --nodes 4 --frames 120 --content volume --volume "$mri" \
    --tf tissue --server-ranks 2 --mode high --compare-mode foveated --json "$OUT/wall-volume-n4-high-vs-foveated.json"
  LP_NUM_THREADS=1 "$BIN/gazecast-bench" --log-level warn wall --nodes 9 --node-width 150 --node-height 512 --frames 36 \
    --content volume --volume "$mri" --tf tissue --server-ranks 2 --compare-server-ranks 1 \
    --json "$OUT/wall-volume-thesis8-k2-vs-k1.json"
}
# --- wall-volume-pairs: docs/benchmarks/wall.md "Rendered content", the K = 2 / K = 1 ratio as
# alternating pairs (which order runs first is the first rank count), since one pair's ratio moves
# with whatever else the machine does. About 5-6 minutes (on 2026-12-18, baea51a: 245 s for three
# pairs each way plus 99 s for two more on the default wall): five pairs each way on the default
# wall (120 frames), two each way on the thesis wall at 1/8 (36 frames). Each JSON's cpu_s
# (cpu_s.frame_loop) says which process took how much of the cores.
bench_wall_volume_pairs() {
  need gazecast-bench gazecast-server gazecast-wall
  local mri=$MRI/ch2better.nii.gz i
  for i in 1 2 3 4 5; do
    LP_NUM_THREADS=1 "$BIN/gazecast-bench" --log-level warn wall --nodes 4 --frames 120 --content volume --volume "$mri" \
      --tf tissue --server-ranks 2 --compare-server-ranks 1 --json "$OUT/wall-volume-n4-k2-vs-k1-pair$i.json"
    LP_NUM_THREADS=1 "$BIN/gazecast-bench" --log-level warn wall --nodes 4 --frames 120 --content volume --volume "$mri" \
      --tf tissue --server-ranks 1 --compare-server-ranks 2 --json "$OUT/wall-volume-n4-k1-vs-k2-pair$i.json"
  done
  for i in 1 2; do
    LP_NUM_THREADS=1 "$BIN/gazecast-bench" --log-level warn wall --nodes 9 --node-width 150 --node-height 512 --frames 36 \
      --content volume --volume "$mri" --tf tissue --server-ranks 2 --compare-server-ranks 1 \
      --json "$OUT/wall-volume-thesis8-k2-vs-k1-pair$i.json"
    LP_NUM_THREADS=1 "$BIN/gazecast-bench" --log-level warn wall --nodes 9 --node-width 150 --node-height 512 --frames 36 \
      --content volume --volume "$mri" --tf tissue --server-ranks 1 --compare-server-ranks 2 \
      --json "$OUT/wall-volume-thesis8-k1-vs-k2-pair$i.json"
  done
}

# --- remote: docs/benchmarks/remote.md (gazecast-bench remote, issue 16). Owner: the remote-session
# engineer. The remote eye-tracked session against sending pixels: samples / foveated-h264 /
# medium-h264 on the same simulated gaze and camera, 1024^2 synthetic Mandelbulb, real UDP on
# loopback, each mode clean and at 1% / 5% loss, dense references every 5th frame, the coder
# table (raw, zstd-delta, x264-packed and the twelve default x264 --slots rows, seven of them the
# screen-aligned level packing, each with its own cast and reconstruction); the samples mode
# codes with x264-levels (the live session's coder since 7fc262d; QP 31-42 since session 9). About 112 s at high priority
# at load 1.3 (2026-12-18, ed50d20); 76 s with five x264 rows at load 7 (5966b12). The whole block
# with the 120-frame run: 137 s at high priority on a quiet machine (db95da0, 2026-12-18, load 3.3 -> 2.3);
# 156 s with --warm-up 2 and the timeline (0f16645, 2026-12-18, load 6.1 -> 5.7).
# Since session 9 the clean runs are rounds (--rounds: round r runs the modes in the order
# rotated by r, so each mode leads as many rounds; --lead-in: an untimed session of the same mode
# right before each timed one) and the latency pools the rounds: 3 x 30 frames per mode here
# (p95 about the 5th largest of 90), 4 x 120 in the second command (the 24th largest of 480).
# The block with both: 180 s at high priority (333aa72, 2026-12-18, load 2.2 -> 2.3); 249 s (ec7fbf3, load 5.6 -> 3.5); 207 s (0e46be4, load 4.0 -> 3.1); 242 s (34a2669, load 3.2 -> 3.1).
bench_remote() {
  need gazecast-bench
  "$BIN/gazecast-bench" remote --frames 30 --rounds 3 --lead-in 5 --json "$OUT/remote-1024.json"
  # Gaze-to-photon over 4 rounds of 120 frames, samples vs foveated-h264 only (each mode leads
  # two rounds): no coder table, no quality frames, one loss run. About 40 s at nice -15, load 2
  # with one round (6968adf).
  "$BIN/gazecast-bench" remote --frames 120 --rounds 4 --lead-in 5 --modes samples foveated-h264 --no-coders --quality-every 0 \
    --losses 0.01 --json "$OUT/remote-latency-120.json"
}

for b in "${SELECTED[@]}"; do run_block "$b"; done
echo "bench.sh: JSON under $OUT"
