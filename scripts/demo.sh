#!/usr/bin/env bash
# The main job on its embedded default: what the foveation model asks of the thesis' display
# (24" 1920x1080 at 60 cm, 1024x1024 viewport). Outputs go to out/demo/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="$root/build/bin"
out="$root/out/demo"
mkdir -p "$out"
"$bin/gazecast-foveation" --json "$out/foveation.json" --png "$out/density.png"
