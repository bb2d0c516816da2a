#!/usr/bin/env bash
# The main job on its embedded default: what the foveation model asks of the thesis' display
# (24" 1920x1080 at 60 cm, 1024x1024 viewport), then a short foveated-rendering benchmark on the
# embedded volume (synthetic:mandelbulb:128): 2 cameras x 2 gazes x 2 frames, regular and
# foveated in the same run. Outputs go to out/demo/; the sampling mask is cached in
# build/cache/masks (the first run builds it: tens of seconds on 2 cores).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="$root/build/bin"
out="$root/out/demo"
mkdir -p "$out"
"$bin/gazecast-foveation" --json "$out/foveation.json" --png "$out/density.png"

# Vulkan (lavapipe on a machine without a GPU) wants a private runtime folder.
if [[ -z "${XDG_RUNTIME_DIR:-}" || ! -d "${XDG_RUNTIME_DIR}" ]]; then
  export XDG_RUNTIME_DIR="$(mktemp -d /tmp/gazecast-runtime.XXXXXX)"
fi
echo
echo "Foveated vs regular raycasting, 1024x1024, synthetic:mandelbulb:128 (2 cameras x 2 gazes x 2 frames):"
"$bin/gazecast-bench" --log-level warn render --resolution 1024x1024 --cameras 2 --gazes 2 --frames 2 \
  --volume synthetic:mandelbulb:128 --json "$out/render.json" --out-dir "$out/render" \
  --mask-cache "$root/build/cache/masks"
echo "Images (regular, foveated with the fixation cross, sparse samples, difference) and plots" \
  "(speedup.png, quality.png): $out/render/"
