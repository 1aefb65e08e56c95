#!/usr/bin/env bash
# gait lqr: designs Γ^β on RABBIT walking and stores it in a gait table; `gait stability` then
# uses the stored gain; a redesign with other weights rewrites the table; bad weights and a TOML
# gait without -o are refused with the documented exit codes. Run by CTest as
#   bash lqr.sh GAIT_EXE SOURCE_DIR BINARY_DIR
set -u
gait="$1"
src="$2"
out_dir="$3/cli_lqr"
fail() { echo "FAIL: $*"; exit 1; }
rm -rf "$out_dir" && mkdir -p "$out_dir"
rabbit="$src/problems/rabbit_walking.toml"
table="$out_dir/rabbit.h5"

"$gait" lqr "$rabbit" >/dev/null 2>&1; rc=$?
[ "$rc" -eq 64 ] || fail "TOML gait without -o: exit $rc, expected 64"

first=$("$gait" lqr "$rabbit" -o "$table" --json) || fail "lqr -o exited $?"
[ -s "$table" ] || fail "no gait table written"
second=$("$gait" lqr "$table" --R 100 --json) || fail "lqr on the table exited $?"
report=$("$gait" stability "$table" --json --no-fd) || fail "stability on the table exited $?"
if command -v python3 >/dev/null 2>&1; then
  python3 - "$first" "$second" "$report" <<'PY' || fail "JSON checks"
import json, sys
a, b, s = (json.loads(x) for x in sys.argv[1:4])
for key in ["file", "section", "states", "parameters", "gain", "open_loop_spectral_radius",
            "closed_loop_spectral_radius", "closed_loop_eigenvalues", "riccati_residual",
            "gain_twin_difference", "doubling_iterations"]:
    assert key in a, key
K = a["gain"]
assert len(K) == len(a["parameters"]) and all(len(row) == len(a["states"]) for row in K)
assert a["closed_loop_spectral_radius"] < 1.0
assert a["riccati_residual"] < 1e-9 and a["gain_twin_difference"] < 1e-8
# Dearer inputs: a smaller gain and a slower closed loop.
norm = lambda M: max(abs(v) for row in M for v in row)
assert norm(b["gain"]) < norm(a["gain"]), (norm(b["gain"]), norm(a["gain"]))
assert b["closed_loop_spectral_radius"] >= a["closed_loop_spectral_radius"] - 1e-12
# The report uses the gain stored by the second design.
assert s["beta"]["gain_source"] == "gait_file", s["beta"]["gain_source"]
assert abs(s["beta"]["spectral_radius"] - b["closed_loop_spectral_radius"]) < 1e-9
PY
fi
if command -v h5ls >/dev/null 2>&1; then
  h5ls -r "$table" | grep -q "/lqr/K" || fail "the table has no /lqr/K"
fi

"$gait" lqr "$table" --Q 1,2,3 >/dev/null 2>&1; rc=$?
[ "$rc" -eq 78 ] || fail "Q with the wrong number of entries: exit $rc, expected 78"
"$gait" lqr "$table" --R -1 >/dev/null 2>&1; rc=$?
[ "$rc" -eq 78 ] || fail "negative R: exit $rc, expected 78"
"$gait" lqr "$table" --parameters no_such_beta >/dev/null 2>&1; rc=$?
[ "$rc" -eq 78 ] || fail "unknown event parameter: exit $rc, expected 78"
echo "PASS"
