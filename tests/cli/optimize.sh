#!/usr/bin/env bash
# gait optimize: bad input gets its documented exit code and names what is wrong; a solve cut
# short by its iteration limit exits 1 and still writes the best point as a readable gait table;
# feasibility stages run before the main solver and say so; --solver lm is accepted; the
# derivative checker's report survives a finishing solve; --rtol/--atol reach the simulations. RABBIT
# walking keeps it to seconds. Run by CTest as
#   bash optimize.sh GAIT_EXE SOURCE_DIR BINARY_DIR
set -u
gait="$1"
src="$2"
out_dir="$3/cli_optimize"
fail() { echo "FAIL: $*"; exit 1; }
rm -rf "$out_dir" && mkdir -p "$out_dir"
rabbit="$src/problems/rabbit_walking.toml"

"$gait" optimize "$out_dir/missing.toml" -o "$out_dir/x.h5" >/dev/null 2>&1; rc=$?
[ "$rc" -eq 66 ] || fail "missing problem file: exit $rc, expected 66"

"$gait" optimize "$rabbit" -o "$out_dir/x.h5" --solver snopt >/dev/null 2>&1; rc=$?
[ "$rc" -eq 64 ] || fail "unknown solver: exit $rc, expected 64"

# A problem file whose stage list names an unknown constraint group: 65, naming file, key, reason.
bad="$out_dir/bad_stage.toml"
sed "s|\.\./data/robots/|$src/data/robots/|" "$rabbit" >"$bad"
sed -i 's/^\[optimisation.solver\]$/[optimisation.solver]\nfeasibility_stages = [["gravity"]]/' "$bad"
message=$("$gait" optimize "$bad" -o "$out_dir/x.h5" 2>&1 >/dev/null); rc=$?
[ "$rc" -eq 65 ] || fail "unknown constraint group: exit $rc, expected 65 ($message)"
case "$message" in
  *bad_stage.toml:*optimisation.solver.feasibility_stages*"unknown constraint group 'gravity'"*) ;;
  *) fail "message does not name file, key and reason: $message" ;;
esac

# The file's formulation (zero dynamics, SLSQP) from the cold start: converged and accepted (exit 0)
# in about a second, the JSON summary naming the formulation.
summary=$("$gait" optimize "$rabbit" -o "$out_dir/zd.h5" --json 2>/dev/null); rc=$?
[ "$rc" -eq 0 ] || fail "zero-dynamics design: exit $rc, expected 0 ($summary)"
echo "$summary" | grep -q '"formulation": "zero_dynamics"' || fail "JSON summary without the formulation: $summary"
echo "$summary" | grep -q '"accepted": true' || fail "zero-dynamics gait not accepted: $summary"
"$gait" optimize "$rabbit" -o "$out_dir/x.h5" --formulation collocation >/dev/null 2>&1; rc=$?
[ "$rc" -eq 64 ] || fail "unknown --formulation: exit $rc, expected 64"
bad_formulation="$out_dir/bad_formulation.toml"
sed "s|\.\./data/robots/|$src/data/robots/|; s/^formulation = .*$/formulation = \"collocation\"/" "$rabbit" >"$bad_formulation"
message=$("$gait" optimize "$bad_formulation" -o "$out_dir/x.h5" 2>&1 >/dev/null); rc=$?
[ "$rc" -eq 65 ] || fail "unknown formulation in the file: exit $rc, expected 65 ($message)"
case "$message" in
  *bad_formulation.toml:*optimisation.formulation*collocation*) ;;
  *) fail "message does not name file, key and value: $message" ;;
esac
# MABEL's running step has three phases: the zero-dynamics formulation says why it cannot take it.
message=$("$gait" optimize "$src/problems/mabel_running.toml" -o "$out_dir/x.h5" --formulation zero_dynamics 2>&1 >/dev/null); rc=$?
[ "$rc" -eq 78 ] || fail "zero dynamics on MABEL: exit $rc, expected 78 ($message)"
echo "$message" | grep -q "one closed-loop domain" || fail "no reason given: $message"

# Two SLSQP evaluations: not converged (exit 1), best point written, table readable by export.
table="$out_dir/rabbit.h5"
log=$("$gait" optimize "$rabbit" -o "$table" --max-iterations 2 2>&1); rc=$?
[ "$rc" -eq 1 ] || fail "iteration-limited solve: exit $rc, expected 1"
[ -s "$table" ] || fail "no gait table written for the best point"
echo "$log" | grep -q "status: max_iterations" || fail "status line missing: $log"
"$gait" export "$table" --format json -o "$out_dir/rabbit.json" || fail "export of the written table exited $?"

# The multiple-shooting formulation: one feasibility stage (speed relaxed), then the main solver,
# here lm with one iteration each.
staged="$out_dir/staged.toml"
sed "s|\.\./data/robots/|$src/data/robots/|" "$rabbit" >"$staged"
sed -i 's/^\[optimisation.solver\]$/[optimisation.solver]\nfeasibility_stages = [["speed"]]/' "$staged"
sed -i '/^options = /d' "$staged"
log=$("$gait" optimize "$staged" -o "$out_dir/staged.h5" --formulation multiple_shooting --solver lm --max-iterations 1 2>&1); rc=$?
[ "$rc" -eq 1 ] || fail "one-iteration lm solve: exit $rc, expected 1 ($log)"
echo "$log" | grep -q "feasibility stage 1 of 1 (lm, relaxed: speed)" || fail "stage header missing: $log"
echo "$log" | grep -q "feasibility stage 1: max_iterations" || fail "stage result missing: $log"
echo "$log" | grep -q "solver lm, target speed" || fail "main solve header missing: $log"
[ -s "$out_dir/staged.h5" ] || fail "no gait table from the staged solve"
# --derivative-test reports Ipopt's checker also when a finishing solve follows Ipopt (whose
# result then is the finisher's): the report comes from the main solve.
finished="$out_dir/finished.toml"
sed "s|\.\./data/robots/|$src/data/robots/|" "$rabbit" >"$finished"
sed -i 's/^finish_with = .*$/finish_with = "fpsqp"/' "$finished"
grep -q '^finish_with = "fpsqp"$' "$finished" || fail "could not set finish_with in $finished"
log=$("$gait" optimize "$finished" -o "$out_dir/finished.h5" --formulation multiple_shooting --derivative-test --max-iterations 0 2>&1); rc=$?
[ "$rc" -eq 1 ] || fail "derivative test with a finishing solve: exit $rc, expected 1 ($log)"
echo "$log" | grep -q "finishing solve (fpsqp)" || fail "no finishing solve: $log"
echo "$log" | grep -q "derivative test (Ipopt, first order, at the initial point): [0-9]* entries flagged" \
  || fail "derivative test report missing with a finishing solve: $log"
# --rtol/--atol reach the step simulations: Ipopt's forward differences of steps simulated to 1e-4
# are noise (RABBIT's cold start: ~150 entries flagged), of steps simulated to 1e-11 they agree.
"$gait" optimize "$rabbit" -o "$out_dir/x.h5" --derivative-test-step 1e-6 >/dev/null 2>&1; rc=$?
[ "$rc" -eq 78 ] || fail "--derivative-test-step without --derivative-test: exit $rc, expected 78"
"$gait" optimize "$rabbit" -o "$out_dir/x.h5" --jobs 0 >/dev/null 2>&1; rc=$?
[ "$rc" -eq 64 ] || fail "--jobs 0: exit $rc, expected 64 (usage)"
flagged() {
  "$gait" optimize "$rabbit" -o "$out_dir/dt.h5" --formulation multiple_shooting --derivative-test \
    --derivative-test-step 1e-6 --max-iterations 0 --rtol "$1" --atol "$2" 2>&1 | sed -n 's/^derivative test (Ipopt, first order, at the initial point): \([0-9]*\) entries flagged$/\1/p'
}
loose=$(flagged 1e-4 1e-5)
tight=$(flagged 1e-11 1e-12)
[ -n "$loose" ] && [ "$loose" -gt 20 ] || fail "at --rtol 1e-4 the checker should flag noise, flagged '$loose'"
[ "$tight" = "0" ] || fail "at --rtol 1e-11 the checker should flag nothing, flagged '$tight'"
echo "optimize: ok"
