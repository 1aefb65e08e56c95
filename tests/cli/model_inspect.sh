#!/usr/bin/env bash
# gait model inspect: JSON output satisfies the equation of motion D q̈ + H = B u + Jᵀ λ and the
# hard-stop reset; errors map to the documented exit codes. Run by CTest as
#   bash model_inspect.sh GAIT_EXE SOURCE_DIR BINARY_DIR
set -u
gait="$1"
src="$2"
fail() { echo "FAIL: $*"; exit 1; }
mabel="$src/data/robots/mabel.toml"
q="3.22,6,0.5,2.89,9,0,0.04,0.1,0.93"
dq="0.3,1,-0.5,-0.2,2,0,0.1,1.2,-0.3"

out=$("$gait" model inspect "$mabel" --q "$q" --dq "$dq" --domain stance --u 1,2,-1,0.5 --reset spring_stop --json) \
  || fail "inspect exited $?"
human=$("$gait" model inspect "$mabel" --q "$q" --dq "$dq" --domain stance) || fail "human-readable inspect exited $?"
grep -q "mass matrix" <<<"$human" || fail "human-readable output has no mass matrix"
grep -q "liftoff" <<<"$human" || fail "human-readable output lists no guard"

if command -v python3 >/dev/null 2>&1; then
  python3 - "$out" <<'PY' || fail "numerical checks"
import json, sys
o = json.loads(sys.argv[1])
n = len(o["coordinates"])
assert n == 9, n
D, H, q, dq = o["mass_matrix"], o["bias"], o["q"], o["dq"]
parts = o["bias_parts"]
for i in range(n):
    assert abs(H[i] - (parts["coriolis"][i] + parts["gravity"][i] - parts["spring"][i] - parts["friction"][i])) < 1e-9
    for j in range(n):
        assert abs(D[i][j] - D[j][i]) < 1e-12, "D not symmetric"
e = o["energy"]
assert abs(e["total"] - e["kinetic"] - e["gravitational"] - e["spring"]) < 1e-9
kinetic = 0.5 * sum(dq[i] * D[i][j] * dq[j] for i in range(n) for j in range(n))
assert abs(kinetic - e["kinetic"]) < 1e-9 * (1 + kinetic), (kinetic, e["kinetic"])
# D q̈ + H − B_d u − Jᵀ λ = 0 with B_d the columns of the domain's inputs.
d = o["domain"]
B = o["input_matrix"]
cols = [o["actuators"].index(name) for name in o["inputs"]]
J, lam, u, ddq = d["constraint_jacobian"], d["lambda"], o["u"], o["ddq"]
scale = 1 + max(abs(h) for h in H)
for i in range(n):
    r = sum(D[i][j] * ddq[j] for j in range(n)) + H[i] - sum(B[i][c] * u[k] for k, c in enumerate(cols)) \
        - sum(J[r_][i] * lam[r_] for r_ in range(len(lam)))
    assert abs(r) < 1e-8 * scale, ("residual", i, r)
names = o["coordinates"]
r = o["reset"]
ix = {name: i for i, name in enumerate(names)}
assert r["q"][ix["q_Bsp_st"]] == 0.0
assert abs(r["dq"][ix["q_Bsp_st"]]) < 1e-12 and abs(r["dq"][ix["q_Bsp_sw"]]) < 1e-12
ls = lambda x, leg: 0.0318 * x[ix["q_mLS_" + leg]] + 0.193 * x[ix["q_Bsp_" + leg]]
assert abs(ls(r["q"], "st") - ls(q, "st")) < 1e-12 and r["q"][ix["q_LA_st"]] == q[ix["q_LA_st"]]
assert r["kinetic_energy_after"] <= r["kinetic_energy_before"] * (1 + 1e-14)
assert abs(o["points"]["hip"]["position"][2] - q[ix["p_v"]]) < 1e-15
PY
else
  echo "note: python3 not found, numerical checks skipped"
fi

# Exit codes: 66 missing file, 65 bad robot file, 78 inconsistent options, 64 missing --q.
"$gait" model inspect "$src/data/robots/no_such_robot.toml" --q 0 >/dev/null 2>&1; rc=$?
[ "$rc" -eq 66 ] || fail "missing file exited $rc, expected 66"
"$gait" model inspect "$src/tests/data/bad_robots/bad_nonpositive_mass.toml" --q 0,0,0,0,0 >/dev/null 2>/tmp/gait_model_$$; rc=$?
[ "$rc" -eq 65 ] || fail "bad robot file exited $rc, expected 65"
grep -q "bodies\[0\].mass" /tmp/gait_model_$$ || fail "bad robot file: key not named on stderr"
"$gait" model inspect "$mabel" --q 1,2,3 >/dev/null 2>&1; rc=$?
[ "$rc" -eq 78 ] || fail "wrong --q size exited $rc, expected 78"
"$gait" model inspect "$mabel" --q "$q" --domain hopping >/dev/null 2>&1; rc=$?
[ "$rc" -eq 78 ] || fail "unknown domain exited $rc, expected 78"
"$gait" model inspect "$mabel" >/dev/null 2>&1; rc=$?
[ "$rc" -eq 64 ] || fail "missing --q exited $rc, expected 64"
rm -f /tmp/gait_model_$$
echo "ok"
