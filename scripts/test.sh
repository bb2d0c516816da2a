#!/usr/bin/env bash
# The whole test suite, as CI runs it: make sure the packages are there, build (preset ci:
# Release, warnings are errors) and run every CTest test (labels unit, gpu, mpi, integration,
# interop, fault, slow). Extra arguments go to ctest, e.g. scripts/test.sh -L unit.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
"$here/setup.sh" --deps-only
cd "$root"
# lavapipe and Xvfb want a private runtime folder; no display is assumed (tests start Xvfb).
# A folder made here is removed when the script exits, pass or fail.
if [[ -z "${XDG_RUNTIME_DIR:-}" ]]; then
  XDG_RUNTIME_DIR="$(mktemp -d /tmp/gazecast-xdg.XXXXXX)"
  trap 'rm -rf "$XDG_RUNTIME_DIR"' EXIT
fi
export XDG_RUNTIME_DIR
chmod 700 "$XDG_RUNTIME_DIR"
unset DISPLAY
cmake --preset ci >/dev/null
cmake --build --preset ci -j "$(nproc)"
ctest --preset ci "$@"
# The whole suite (no arguments, as CI runs it) ends with a short libFuzzer run of every harness
# (fuzz/, clang + ASan/UBSan, build-fuzz/); a finding fails CI. A ctest slice skips it.
if (($# == 0)); then
  "$here/fuzz.sh" --short
fi
