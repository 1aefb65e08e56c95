#!/usr/bin/env bash
# gait stability: the eigenvalue report of RABBIT walking (touchdown section chosen by default,
# the gait has no subphases) as JSON with the documented keys (docs/stability.md); the
# sensitivity and finite-difference Jacobians agree; Γ^β is stabilising with a small Riccati
# residual; the eigenvalue figure is written; errors map to exit codes. Run by CTest as
#   bash stability.sh GAIT_EXE SOURCE_DIR BINARY_DIR
set -u
gait="$1"
src="$2"
out_dir="$3/cli_stability"
fail() { echo "FAIL: $*"; exit 1; }
rm -rf "$out_dir" && mkdir -p "$out_dir"
rabbit="$src/problems/rabbit_walking.toml"

json=$("$gait" stability "$rabbit" --json -o "$out_dir/eigenvalues.svg") || fail "stability --json exited $?"
[ -s "$out_dir/eigenvalues.svg" ] || fail "no eigenvalue figure written"
grep -q "<svg" "$out_dir/eigenvalues.svg" || fail "the figure is not SVG"
if command -v python3 >/dev/null 2>&1; then
  python3 - "$json" <<'PY' || fail "JSON checks"
import json, sys
o = json.loads(sys.argv[1])
for key in ["file", "section", "converged", "coordinates", "newton", "fixed_point", "period", "step_length",
            "speed", "jacobian_check", "inner_loop", "restricted", "beta", "decay", "beta_gamma", "figure"]:
    assert key in o, key
assert o["section"] == "touchdown", o["section"]
assert o["converged"] is True
n = len(o["coordinates"])
assert len(o["fixed_point"]["state"]) == n
assert o["fixed_point"]["residual"] < 1e-7
for report in [o["inner_loop"], o["beta"]]:
    for key in ["spectral_radius", "dominant_eigenvalue", "classification", "eigenvalues"]:
        assert key in report, key
    assert len(report["eigenvalues"]) >= n
    moduli = [e["modulus"] for e in report["eigenvalues"]]
    assert abs(max(moduli) - report["spectral_radius"]) < 1e-12
    for e in report["eigenvalues"]:
        assert abs((e["re"] ** 2 + e["im"] ** 2) ** 0.5 - e["modulus"]) < 1e-12
jc = o["jacobian_check"]
assert jc["finite_differences"] is True
assert jc["relative_difference"] < 1e-5, jc
assert jc["B_relative_difference"] < 1e-5, jc
b = o["beta"]
assert b["spectral_radius"] < 1.0
assert b["spectral_radius"] < o["inner_loop"]["spectral_radius"]
assert b["riccati_residual"] < 1e-9
assert b["gain_source"] == "designed"
assert b["gain_twin_difference"] < 1e-8
assert o["beta_gamma"] is None  # RABBIT's problem file defines no Γ^γ
# Acceptance: a perturbation along the dominant mode decays at ρ (within 20 %).
for name, report in [("inner_loop", o["inner_loop"]), ("beta", b)]:
    d = o["decay"][name]
    assert abs(d["predicted"] - report["spectral_radius"]) < 1e-9, (name, d)
    assert abs(d["observed"] - d["predicted"]) < 0.2 * d["predicted"], (name, d)
    assert d["deviations"][-1] < d["deviations"][0]
assert o["newton"]["status"] in ["converged", "no_decrease", "iterations_exhausted"]
PY
fi

text=$("$gait" stability "$rabbit" --no-fd) || fail "text report exited $?"
grep -q "inner loop only" <<<"$text" || fail "text report has no inner-loop eigenvalues"
grep -q "with Gamma^beta" <<<"$text" || fail "text report has no Gamma^beta eigenvalues"
grep -q "Riccati residual" <<<"$text" || fail "text report has no Riccati residual"

"$gait" stability "$rabbit" --section sc_sd >/dev/null 2>&1; rc=$?
[ "$rc" -eq 78 ] || fail "a section the gait does not have: exit $rc, expected 78"
"$gait" stability "$rabbit" --section apex >/dev/null 2>&1; rc=$?
[ "$rc" -eq 78 ] || fail "unknown section: exit $rc, expected 78"
"$gait" stability "$out_dir/missing.h5" >/dev/null 2>&1; rc=$?
[ "$rc" -eq 66 ] || fail "missing gait file: exit $rc, expected 66"
"$gait" stability >/dev/null 2>&1; rc=$?
[ "$rc" -eq 64 ] || fail "no gait given: exit $rc, expected 64"
echo "PASS"
