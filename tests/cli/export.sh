#!/usr/bin/env bash
# gait export: CSV, JSON and C header from a fixture gait table; exit codes for missing (66),
# corrupt (65) and uncreatable (73) files and a bad format (64); and the export/plot path on a real
# gait file written by gait lqr (JSON, compiled C header, CSV and phase plot refused with clear messages).
# Fixtures come from the test executable test_io_fixture (tests/test_io_fixture.cpp).
set -u
gait="$1" source_dir="$2" binary_dir="$3"
fail() { echo "FAIL: $*"; exit 1; }
work="$binary_dir/test-scratch/cli-export"
rm -rf "$work" && mkdir -p "$work"
fixture="$binary_dir/tests/test_io_fixture"
[ -x "$fixture" ] || fail "fixture writer $fixture not built"
GAIT_IO_FIXTURE_DIR="$work" "$fixture" >"$work/fixture.log" 2>&1 || fail "fixture writer failed: $(cat "$work/fixture.log")"

expect_exit() {  # expected-code description command...
  local expected="$1" what="$2"; shift 2
  "$@" >"$work/out" 2>"$work/err"; local rc=$?
  [ "$rc" -eq "$expected" ] || fail "$what: exit $rc, expected $expected; stderr: $(cat "$work/err")"
}

# CSV: a header and one row per sample (gait.h5 has 40 stance + 25 flight samples).
expect_exit 0 "csv export" "$gait" export "$work/gait.h5" --format csv -o "$work/gait.csv"
head -1 "$work/gait.csv" | grep -q '^segment,domain,t \[s\],q_LA_st \[rad\]' || fail "csv header: $(head -1 "$work/gait.csv")"
rows=$(($(wc -l <"$work/gait.csv") - 1))
[ "$rows" -eq 65 ] || fail "csv has $rows data rows, expected 65"
grep -q '^1_flight,flight,' "$work/gait.csv" || fail "csv lacks flight rows"

expect_exit 0 "json export" "$gait" export "$work/gait.h5" -f json -o "$work/gait.json"
grep -q '"schema": "gait-table-json"' "$work/gait.json" || fail "json schema key missing"
if grep -q '"file_text"' "$work/gait.json"; then fail "json contains sources without --with-sources"; fi
expect_exit 0 "json export with sources" "$gait" export "$work/gait.h5" -f json --with-sources -o "$work/src.json"
grep -q '"file_text"' "$work/src.json" || fail "--with-sources did not embed the files"
if command -v python3 >/dev/null 2>&1; then
  python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); assert len(d["domains"][0]["alpha"]) == 3' "$work/gait.json" \
    || fail "json does not parse or alpha is not [outputs][coefficients]"
fi

expect_exit 0 "c-header export" "$gait" export "$work/gait.h5" -f c-header -o "$work/gait_table.h"
grep -q '#ifndef GAIT_TABLE_H' "$work/gait_table.h" || fail "include guard"
if command -v cc >/dev/null 2>&1; then
  cc -std=c99 -pedantic -Wall -Wextra -Werror -I"$work" "$source_dir/tests/c_header/eval_outputs.c" -o "$work/eval" \
    2>"$work/cc.log" || fail "generated header does not compile: $(cat "$work/cc.log")"
  "$work/eval" 0 0.5 1 | grep -q '^output stance 0 0.5 ' || fail "compiled evaluator printed nothing for stance"
fi

# Failures and their exit codes; a failed export leaves no output behind.
expect_exit 66 "missing input" "$gait" export "$work/nope.h5" -f csv -o "$work/x.csv"
grep -q "nope.h5" "$work/err" || fail "missing input: file not named"
expect_exit 65 "truncated input" "$gait" export "$work/truncated.h5" -f json -o "$work/x.json"
grep -q "truncated" "$work/err" || fail "truncated input: reason not given: $(cat "$work/err")"
expect_exit 65 "not HDF5" "$gait" export "$work/not_hdf5.h5" -f json -o "$work/x.json"
grep -q "not an HDF5 file" "$work/err" || fail "not-HDF5 input: reason not given"
expect_exit 65 "library is not a gait table" "$gait" export "$work/shard_a.h5" -f json -o "$work/x.json"
expect_exit 65 "csv without trajectories" "$gait" export "$work/bare.h5" -f csv -o "$work/x.csv"
expect_exit 73 "uncreatable output" "$gait" export "$work/gait.h5" -f csv -o "$work/no/such/dir/x.csv"
expect_exit 64 "unknown format" "$gait" export "$work/gait.h5" -f xml -o "$work/x.xml"
[ ! -e "$work/x.csv" ] && [ ! -e "$work/x.json" ] || fail "a failed export left an output file"
ls -a "$work" | grep -q '\.tmp-' && fail "temporary file left behind"

# A real gait file, not a fixture: gait lqr on the shipped RABBIT problem's hand-built gait
# writes the gait with its stability analysis and LQR design but no sampled trajectories.
real="$work/rabbit_lqr.h5"
expect_exit 0 "gait lqr on RABBIT" "$gait" lqr "$source_dir/problems/rabbit_walking.toml" -o "$real"
expect_exit 0 "json of a real file" "$gait" export "$real" -f json -o "$work/real.json"
grep -q '"lqr"' "$work/real.json" || fail "real json has no lqr section"
expect_exit 0 "c-header of a real file" "$gait" export "$real" -f c-header -o "$work/rabbit_gait.h"
grep -q '#define GAIT_HAS_LQR' "$work/rabbit_gait.h" || fail "real header has no LQR gain"
if command -v cc >/dev/null; then
  printf '#include "rabbit_gait.h"\nint main(void) { return gait_desired_output(&gait_domains[0], 0, 0.5) != gait_desired_output(&gait_domains[0], 0, 0.5); }\n' \
    >"$work/real_main.c"
  cc -std=c99 -pedantic -Wall -Wextra -Werror -I"$work" "$work/real_main.c" -o "$work/real_main" 2>"$work/cc.err" \
    || fail "the real header does not compile: $(cat "$work/cc.err")"
  "$work/real_main" || fail "the real header's evaluator returned NaN"
fi
expect_exit 65 "csv of a file without trajectories" "$gait" export "$real" -f csv -o "$work/real.csv"
grep -q "rabbit_lqr.h5" "$work/err" && grep -q "trajectories" "$work/err" \
  || fail "missing trajectories: message does not name the file and what is missing: $(cat "$work/err")"
for ext in svg png; do
  expect_exit 0 "eigenvalue plot of a real file ($ext)" "$gait" plot "$real" -w eigenvalues -o "$work/real_eig.$ext"
done
grep -q 'unit circle' "$work/real_eig.svg" || fail "real eigenvalue plot has no unit circle in its legend"
expect_exit 65 "phase plot without trajectories" "$gait" plot "$real" -w phase -o "$work/real_phase.svg"
grep -q "no sampled trajectories" "$work/err" || fail "phase plot: unclear message: $(cat "$work/err")"
if [ -x /usr/bin/h5dump ]; then
  /usr/bin/h5dump -H "$real" >"$work/real.dump" 2>&1 || fail "h5dump cannot read the real file: $(head "$work/real.dump")"
  grep -q 'GROUP "lqr"' "$work/real.dump" || fail "h5dump shows no /lqr group"
fi
echo "ok"
