#!/usr/bin/env bash
# gait plot: every figure as SVG and PNG from a fixture gait table; missing data (65), missing
# input (66), uncreatable output (73), unknown extension or coordinate (78), bad --what (64).
set -u
gait="$1" source_dir="$2" binary_dir="$3"
fail() { echo "FAIL: $*"; exit 1; }
work="$binary_dir/test-scratch/cli-plot"
rm -rf "$work" && mkdir -p "$work"
fixture="$binary_dir/tests/test_io_fixture"
[ -x "$fixture" ] || fail "fixture writer $fixture not built"
GAIT_IO_FIXTURE_DIR="$work" "$fixture" >"$work/fixture.log" 2>&1 || fail "fixture writer failed: $(cat "$work/fixture.log")"

expect_exit() {
  local expected="$1" what="$2"; shift 2
  "$@" >"$work/out" 2>"$work/err"; local rc=$?
  [ "$rc" -eq "$expected" ] || fail "$what: exit $rc, expected $expected; stderr: $(cat "$work/err")"
}

png_signature=$(printf '\211PNG\r\n\032\n' | od -An -tx1)
for what in eigenvalues phase torques grf outputs stick; do
  expect_exit 0 "$what svg" "$gait" plot "$work/gait.h5" --what "$what" -o "$work/$what.svg"
  head -c 5 "$work/$what.svg" | grep -q '<?xml' || fail "$what.svg does not start with <?xml"
  tail -c 7 "$work/$what.svg" | grep -q '</svg>' || fail "$what.svg does not end with </svg>"
  expect_exit 0 "$what png" "$gait" plot "$work/gait.h5" -w "$what" -o "$work/$what.png"
  [ "$(head -c 8 "$work/$what.png" | od -An -tx1)" = "$png_signature" ] || fail "$what.png has no PNG signature"
done
expect_exit 0 "chosen coordinates" "$gait" plot "$work/gait.h5" -w phase -c q_Tor,p_v -o "$work/two.svg"
grep -q '>q_Tor (rad)</text>' "$work/two.svg" || fail "phase portrait of q_Tor missing its axis label"
if grep -q '>q_LA_st (rad)</text>' "$work/two.svg"; then fail "phase portrait plotted an unrequested coordinate"; fi
expect_exit 0 "one stick step, custom size" "$gait" plot "$work/gait.h5" -w stick -s 1 --width 640 --height 400 -o "$work/one.png"
[ "$(od -An -tx1 -j16 -N8 "$work/one.png" | tr -d ' \n')" = "0000028000000190" ] || fail "PNG is not 640x400"

expect_exit 65 "no eigenvalues" "$gait" plot "$work/bare.h5" -w eigenvalues -o "$work/x.svg"
grep -q "no Poincaré-map eigenvalues" "$work/err" || fail "missing-data message: $(cat "$work/err")"
grep -q "bare.h5" "$work/err" || fail "missing-data message does not name the file"
expect_exit 65 "no trajectories" "$gait" plot "$work/bare.h5" -w torques -o "$work/x.png"
expect_exit 66 "missing input" "$gait" plot "$work/nope.h5" -w stick -o "$work/x.svg"
expect_exit 65 "corrupt input" "$gait" plot "$work/truncated.h5" -w stick -o "$work/x.svg"
expect_exit 73 "uncreatable output" "$gait" plot "$work/gait.h5" -w grf -o "$work/missing/dir/x.svg"
expect_exit 78 "unknown extension" "$gait" plot "$work/gait.h5" -w grf -o "$work/x.pdf"
expect_exit 78 "unknown coordinate" "$gait" plot "$work/gait.h5" -w phase -c q_knee -o "$work/x.svg"
expect_exit 64 "unknown plot" "$gait" plot "$work/gait.h5" -w bode -o "$work/x.svg"
[ ! -e "$work/x.svg" ] && [ ! -e "$work/x.png" ] || fail "a failed plot left an output file"
echo "ok"
