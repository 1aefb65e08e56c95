#!/usr/bin/env bash
# gait sweep on RABBIT walking over three speeds: every speed is either an accepted gait or a
# recorded failure (exit 0 only when none failed), shards 1/2 + 2/2 merged cover exactly the
# unsharded run's speeds, --jobs 2 (worker processes) covers them too and leaves no temporary
# files, --init starts the first solve of each block from a given table, --accept-checked never
# keeps a gait that fails a check, and bad options, missing input and uncreatable output give their exit codes.
# The solves are capped at one Ipopt iteration so that the test takes seconds: what it checks is
# the sweep's bookkeeping, not the optimiser's convergence (tests/test_gaitopt_* do that).
set -u
gait="$1" source_dir="$2" binary_dir="$3"
fail() { echo "FAIL: $*"; exit 1; }
work="$binary_dir/test-scratch/cli-sweep"
rm -rf "$work" && mkdir -p "$work"

# The shipped problem (robot, controller, hand-built gait) with its robot path made absolute and
# its [optimisation] sections replaced by the defaults at 0.5 m/s: the initial guess then comes
# from the hand-built gait, which is cheap, and the test does not depend on the tuning of the
# shipped optimisation settings.
problem="$work/rabbit_walking.toml"
awk -v robot="$source_dir/data/robots/rabbit.toml" '
  /^\[\[?optimisation/ { skip = 1; next }
  /^\[/ { skip = 0 }
  skip { next }
  /^file = / { print "file = \"" robot "\""; next }
  { print }' "$source_dir/problems/rabbit_walking.toml" >"$problem"
printf '\n[optimisation]\nspeed = 0.5\n' >>"$problem"
grid="0.45:0.55:0.05"
limits=(--max-iterations 1)

run() {  # run EXPECTED-CODES WHAT CMD...: exit code must be one of EXPECTED-CODES (comma list)
  local expected="$1" what="$2"; shift 2
  "$@" >"$work/out" 2>"$work/err"; rc=$?
  [[ ",$expected," == *",$rc,"* ]] || fail "$what: exit $rc, expected $expected; stdout: $(cat "$work/out"); stderr: $(cat "$work/err")"
}

# The "solved:" and "failed:" lines of a summary, as one sorted list of speeds.
attempted() {
  grep -E '^  (solved|failed):' "$1" | sed -E 's/^  (solved|failed)://; s/\([a-z_]+\)//g; s/none//g' | tr ' ' '\n' \
    | grep -v '^$' | sort -g | tr '\n' ' '
}
failed_count() { grep -E '^  failed:' "$1" | sed -E 's/^  failed://; s/none//' | grep -o '(' | wc -l; }

# Exit 0 exactly when no speed failed, 1 when some did.
check_exit_matches_failures() {
  local code="$1" summary="$2" what="$3" n
  n=$(failed_count "$summary")
  if [ "$n" -eq 0 ]; then [ "$code" -eq 0 ] || fail "$what: no failure listed but exit $code"
  else [ "$code" -eq 1 ] || fail "$what: $n failures listed but exit $code"; fi
}

# --- unsharded, one process
run 0,1 "unsharded sweep" "$gait" sweep "$problem" --speeds "$grid" -o "$work/full.h5" "${limits[@]}"
full_code=$rc
cp "$work/out" "$work/full.out"
[ -f "$work/full.h5" ] || fail "the sweep wrote no library"
for v in 0.45 0.5 0.55; do
  grep -qE "^sweep: $v m/s: (accepted|FAILED [a-z_]+)" "$work/full.out" || fail "no report for $v m/s: $(cat "$work/full.out")"
done
check_exit_matches_failures "$full_code" "$work/full.out" "unsharded sweep"
[ "$(attempted "$work/full.out")" = "0.45 0.5 0.55 " ] || fail "unsharded speeds: '$(attempted "$work/full.out")'"
if [ -x /usr/bin/h5dump ]; then
  /usr/bin/h5dump -a /schema "$work/full.h5" | grep -q '"gait-library"' || fail "library schema attribute"
  if [ "$(failed_count "$work/full.out")" -gt 0 ]; then
    /usr/bin/h5dump -a /library/failures/reasons "$work/full.h5" | grep -q 'ipopt\|error\|rejected' \
      || fail "failure reasons are not recorded: $(/usr/bin/h5dump -g /library/failures "$work/full.h5")"
  fi
fi
# Reading the library back through gait merge lists the same speeds.
run 0 "re-read the library" "$gait" merge "$work/full.h5" -o "$work/full_again.h5"
[ "$(attempted "$work/out")" = "$(attempted "$work/full.out")" ] || fail "library read back: $(cat "$work/out")"

# --- two shards (contiguous blocks: 1/2 = 0.45, 2/2 = 0.5 0.55), merged
run 0,1 "shard 1/2" "$gait" sweep "$problem" --speeds "$grid" --shard 1/2 -o "$work/shard1.h5" "${limits[@]}" -q
[ "$(attempted "$work/out")" = "0.45 " ] || fail "shard 1/2 speeds: '$(attempted "$work/out")'"
run 0,1 "shard 2/2" "$gait" sweep "$problem" --speeds "$grid" --shard 2/2 -o "$work/shard2.h5" "${limits[@]}" -q
[ "$(attempted "$work/out")" = "0.5 0.55 " ] || fail "shard 2/2 speeds: '$(attempted "$work/out")'"
run 0 "merge shards" "$gait" merge "$work/shard2.h5" "$work/shard1.h5" -o "$work/merged.h5"
[ "$(attempted "$work/out")" = "$(attempted "$work/full.out")" ] \
  || fail "merged shards '$(attempted "$work/out")' differ from the unsharded run '$(attempted "$work/full.out")'"

# --- two worker processes
run 0,1 "--jobs 2" "$gait" sweep "$problem" --speeds "$grid" --jobs 2 -o "$work/jobs.h5" "${limits[@]}" -q
check_exit_matches_failures "$rc" "$work/out" "--jobs 2"
grep -q "worker_failed" "$work/out" && fail "a worker process failed: $(cat "$work/out" "$work/err")"
[ "$(attempted "$work/out")" = "$(attempted "$work/full.out")" ] || fail "--jobs 2 speeds: '$(attempted "$work/out")'"
leftovers=$(find "$work" -name '.*worker*')
[ -z "$leftovers" ] || fail "temporary worker files left behind: $leftovers"

# --- a worker that dies: its speeds are recorded as worker_failed, the other worker's are kept
"$gait" sweep "$problem" --speeds 0.45,0.55 --jobs 2 -o "$work/killed.h5" --max-iterations 3 -q \
  >"$work/killed.out" 2>"$work/killed.err" &
parent=$!
victim=""
for _ in $(seq 1 50); do
  victim=$(ps -o pid= --ppid "$parent" 2>/dev/null | head -n 1 | tr -d ' ')
  [ -n "$victim" ] && break
  sleep 0.05
done
[ -n "$victim" ] && kill -KILL "$victim" 2>/dev/null
wait "$parent"; killed_rc=$?
if [ -n "$victim" ] && grep -q "killed by signal 9" "$work/killed.err"; then
  [ "$killed_rc" -eq 1 ] || fail "a killed worker: exit $killed_rc, expected 1"
  grep -q "(worker_failed)" "$work/killed.out" || fail "killed worker's speed not recorded: $(cat "$work/killed.out")"
  [ "$(attempted "$work/killed.out")" = "0.45 0.55 " ] || fail "after a killed worker: '$(attempted "$work/killed.out")'"
  [ -z "$(find "$work" -name '.killed.h5.worker*')" ] || fail "temporary files of the killed worker left behind"
else
  echo "note: the worker finished before it could be killed; worker failure not exercised"
fi

# --- --init: the first solve of each block starts from a given gait table
run 0,1 "a table to start from" "$gait" optimize "$problem" --max-iterations 0 -o "$work/start.h5"
[ -f "$work/start.h5" ] || fail "gait optimize wrote no table to start from"
run 0,1 "--init" "$gait" sweep "$problem" --speeds 0.5,0.55 --init "$work/start.h5" -o "$work/init.h5" "${limits[@]}"
grep -q "^sweep: 0.5 m/s: .*start from $work/start.h5" "$work/out" || fail "--init not used first: $(cat "$work/out")"
run 0,1 "--init with --jobs 2" "$gait" sweep "$problem" --speeds 0.5,0.55 --init "$work/start.h5" --jobs 2 \
  -o "$work/init2.h5" "${limits[@]}"
[ "$(grep -c "start from $work/start.h5" "$work/out")" -eq 2 ] || fail "--init not passed to both workers: $(cat "$work/out")"
run 66 "missing --init table" "$gait" sweep "$problem" --speeds 0.5 --init "$work/nope.h5" --jobs 2 -o "$work/x.h5"
grep -q "worker" "$work/out" "$work/err" && fail "a missing --init table reached the workers: $(cat "$work/out" "$work/err")"

# --- --accept-checked keeps an unconverged gait only when every acceptance check passes: the
# hand-built gait at 0.5 m/s (no iteration) is not periodic, so it stays a failure, with the
# failed checks named
run 1 "--accept-checked, failing checks" "$gait" sweep "$problem" --speeds 0.5 --max-iterations 0 --accept-checked \
  -o "$work/checked.h5"
grep -q "^sweep: 0.5 m/s: FAILED max_iterations.*acceptance checks failed: periodic" "$work/out" \
  || fail "--accept-checked with a failing check: $(cat "$work/out")"

# --- errors
run 78 "bad grid" "$gait" sweep "$problem" --speeds 0.5:0.4:0.1 -o "$work/x.h5"
grep -q "LAST" "$work/err" || fail "bad grid message: $(cat "$work/err")"
run 78 "not a number" "$gait" sweep "$problem" --speeds 0.5,fast -o "$work/x.h5"
run 78 "shard index 0" "$gait" sweep "$problem" --speeds "$grid" --shard 0/2 -o "$work/x.h5"
run 78 "shard index > count" "$gait" sweep "$problem" --speeds "$grid" --shard 3/2 -o "$work/x.h5"
run 78 "more shards than speeds" "$gait" sweep "$problem" --speeds "$grid" --shard 1/4 -o "$work/x.h5"
# The issue's grid 0.8:3.0:0.2 has 12 speeds (3.0 included despite rounding): 13 shards are too many.
run 78 "13 shards of 0.8:3.0:0.2" "$gait" sweep "$problem" --speeds 0.8:3.0:0.2 --shard 13/13 -o "$work/x.h5"
grep -q "grid of 12 speeds" "$work/err" || fail "0.8:3.0:0.2 is not a grid of 12 speeds: $(cat "$work/err")"
run 78 "no jobs" "$gait" sweep "$problem" --speeds "$grid" --jobs 0 -o "$work/x.h5"
run 66 "missing problem" "$gait" sweep "$work/nope.toml" --speeds "$grid" -o "$work/x.h5"
run 73 "uncreatable output" "$gait" sweep "$problem" --speeds 0.5 -o "$work/no/dir/x.h5"
run 64 "no output" "$gait" sweep "$problem" --speeds "$grid"
[ ! -e "$work/x.h5" ] || fail "a failed sweep left an output file"
echo "ok"
