#!/usr/bin/env bash
# The main job: the whole chain on the default MABEL running problem (problems/mabel_running.toml).
# Builds gait (installing the Debian dependencies if any is missing), then
#   optimize -> stability -> lqr -> stability (with the outer loop) -> validate -> simulate (with Γ^β)
#   -> export (csv, json, c-header) -> plot (eigenvalues, phase, torques, grf, outputs, stick)
# and writes every result under out/ (or the folder given as $1). Each stage's output is also
# kept as a log in that folder. Exit status: 0 when every stage succeeded, else the first failing
# stage's exit code (the stages after it still run when they have an input to work on); the
# ten-step inner-loop simulation is listed but not counted (see report() below).
set -uo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-"$here/out"}
problem=${GAIT_PROBLEM:-"$here/problems/mabel_running.toml"}
jobs=${GAIT_JOBS:-2}
# The optimiser writes its best point when this wall-time limit (s) is hit.
max_time=${GAIT_OPTIMIZE_MAX_TIME:-6000}

bash "$here/scripts/install-deps.sh" || exit $?
cmake -S "$here" -B "$here/build" -DCMAKE_BUILD_TYPE=Release > /dev/null || exit 70
cmake --build "$here/build" -j"$jobs" --target gait_cli || exit 70
gait="$here/build/bin/gait"
mkdir -p "$out" || exit 73
# Outputs are named after the problem: out/mabel_running.h5 for the default one.
problem_name=$(basename "$problem" .toml)
gait_file="$out/$problem_name.h5"

status=0
summary=()
# run_stage COUNTED NAME LOG COMMAND...: runs COMMAND, tees its stdout into LOG, records the exit
# code; with COUNTED = no the code is listed but does not decide the job's.
run_stage() {
  local counted=$1 name=$2 log=$3
  shift 3
  echo "== $name: $*"
  "$@" | tee "$log"
  local code=${PIPESTATUS[0]}
  local note=""
  [ "$counted" = yes ] || note=" (inner loop only; listed, not counted)"
  summary+=("$(printf '%-22s exit %-3s %s%s' "$name" "$code" "$log" "$note")")
  if [ "$counted" = yes ] && [ "$code" -ne 0 ] && [ "$status" -eq 0 ]; then status=$code; fi
  return 0
}
stage() { run_stage yes "$@"; }
# The inner loop alone: a gait whose inner loop is unstable, as the cheapest MABEL gait is
# (ρ = 31.8; stable with Γ^β), falls there by design of the gait, not by a failure of the job, so
# that run is listed, not counted. The counted simulation runs with Γ^β, as the robot would.
report() { run_stage no "$@"; }

"$gait" --version
stage optimize "$out/optimize.txt" "$gait" optimize "$problem" -o "$gait_file" --max-time "$max_time" --jobs "$jobs"
if [ -f "$gait_file" ]; then
  stage stability "$out/stability.txt" "$gait" stability "$gait_file" -o "$out/eigenvalues_inner_loop.svg"
  stage stability-json "$out/stability.json" "$gait" stability "$gait_file" --json --no-fd
  stage lqr "$out/lqr.txt" "$gait" lqr "$gait_file"
  stage stability-lqr "$out/stability_lqr.txt" "$gait" stability "$gait_file" --no-fd
  stage validate "$out/validate.txt" "$gait" validate "$gait_file" --jobs "$jobs"
  stage simulate "$out/simulate.txt" "$gait" simulate "$gait_file" --steps 10 --outer-loop beta -o "$out/trajectory.csv"
  report simulate-inner-loop "$out/simulate_inner_loop.txt" "$gait" simulate "$gait_file" --steps 10 \
    -o "$out/trajectory_inner_loop.csv"
  stage export-csv "$out/export_csv.txt" "$gait" export "$gait_file" --format csv -o "$out/$problem_name.csv"
  stage export-json "$out/export_json.txt" "$gait" export "$gait_file" --format json -o "$out/$problem_name.json"
  stage export-c-header "$out/export_c.txt" "$gait" export "$gait_file" --format c-header -o "$out/${problem_name}_gait.h"
  for what in eigenvalues phase torques grf outputs stick; do
    stage "plot-$what" "$out/plot_$what.txt" "$gait" plot "$gait_file" --what "$what" -o "$out/$what.png"
    "$gait" plot "$gait_file" --what "$what" -o "$out/$what.svg" > /dev/null || true
  done
fi

echo
echo "main job: results in $out"
printf '  %s\n' "${summary[@]}"
exit "$status"
