#!/usr/bin/env bash
# The main job: builds gait (installing Debian dependencies if needed) and runs the MABEL
# running pipeline on the default problem, writing everything under out/ (or $1).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-"$here/out"}
jobs=${GAIT_JOBS:-2}
bash "$here/scripts/install-deps.sh"
cmake -S "$here" -B "$here/build" -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$here/build" -j"$jobs" --target gait_cli
gait="$here/build/bin/gait"
mkdir -p "$out"
"$gait" --version
