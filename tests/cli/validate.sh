#!/usr/bin/env bash
# gait validate: the default campaign of RABBIT walking has at least 50 runs, every run reports
# its outcome and the summary counts them per configuration; a campaign file with a fall reports
# the fall; threads do not change the outcomes; malformed cases and configurations map to exit
# codes. Run by CTest as
#   bash validate.sh GAIT_EXE SOURCE_DIR BINARY_DIR
set -u
gait="$1"
src="$2"
out_dir="$3/cli_validate"
fail() { echo "FAIL: $*"; exit 1; }
rm -rf "$out_dir" && mkdir -p "$out_dir"
rabbit="$src/problems/rabbit_walking.toml"

default=$("$gait" validate "$rabbit" --steps 2 --jobs 2 --json) || fail "default campaign exited $?"

cat >"$out_dir/campaign.toml" <<'TOML'
[validation]
steps = 6
tolerance = 1e-3
configurations = ["none", "beta"]

[[validation.cases]]
name = "nominal"
kind = "nominal"

[[validation.cases]]
name = "hip_rate_small"
kind = "coordinate"
coordinate = "dq.q_hip_st"
delta = 0.02

[[validation.cases]]
name = "torso_thrown_back"
kind = "coordinate"
coordinate = "dq.q_Tor"
delta = -8.0
TOML
one=$("$gait" validate "$rabbit" --campaign "$out_dir/campaign.toml" --jobs 1 --json) || fail "campaign --jobs 1 exited $?"
two=$("$gait" validate "$rabbit" --campaign "$out_dir/campaign.toml" --jobs 2 --json) || fail "campaign --jobs 2 exited $?"
text=$("$gait" validate "$rabbit" --campaign "$out_dir/campaign.toml" --steps 1 --configurations none) || fail "text report exited $?"
grep -q "converged runs per configuration" <<<"$text" || fail "text report has no summary"

if command -v python3 >/dev/null 2>&1; then
  python3 - "$default" "$one" "$two" <<'PY' || fail "JSON checks"
import json, sys
d, a, b = (json.loads(x) for x in sys.argv[1:4])
for key in ["file", "section", "jobs", "wall_time", "steps", "tolerance", "runs", "summary"]:
    assert key in d, key
assert d["section"] == "touchdown"
assert len(d["runs"]) >= 50, len(d["runs"])
assert d["jobs"] == 2 and d["steps"] == 2
for r in d["runs"]:
    for key in ["case", "kind", "configuration", "outcome", "wall_time"]:
        assert key in r, key
    assert r["outcome"] in ["converged", "not_converged", "fell"], r
    for key in ["steps_run", "steps_to_converge", "initial_deviation", "worst_deviation", "final_deviation",
                "average_speed", "cost_of_transport", "deviations", "reason"]:
        assert key in r, key
    assert r["worst_deviation"] >= max(r["initial_deviation"], r["final_deviation"]) - 1e-15
    assert len(r["deviations"]) == r["steps_run"] + 1
# Every run counted once in its configuration.
assert sorted(s["configuration"] for s in d["summary"]) == sorted(set(r["configuration"] for r in d["runs"]))
for s in d["summary"]:
    mine = [r for r in d["runs"] if r["configuration"] == s["configuration"]]
    assert s["runs"] == len(mine)
    assert s["converged"] + s["not_converged"] + s["fell"] + s["errors"] == s["runs"]
    assert s["converged"] == sum(r["outcome"] == "converged" for r in mine)
nominal = [r for r in d["runs"] if r["case"] == "nominal"]
assert nominal and all(r["outcome"] == "converged" and r["steps_to_converge"] == 0 for r in nominal)
# The campaign file: the fall is a fall, in every configuration; threads change nothing.
assert len(a["runs"]) == 6
for r in a["runs"]:
    if r["case"] == "torso_thrown_back":
        assert r["outcome"] == "fell" and r["reason"], r
        assert r["steps_run"] < 6
    else:
        assert r["outcome"] in ["converged", "not_converged"], r
key = lambda r: (r["case"], r["configuration"])
for x, y in zip(sorted(a["runs"], key=key), sorted(b["runs"], key=key)):
    assert key(x) == key(y) and x["outcome"] == y["outcome"] and x["steps_run"] == y["steps_run"]
    assert abs(x["final_deviation"] - y["final_deviation"]) <= 1e-12 * (1 + abs(x["final_deviation"]))
PY
fi

cat >"$out_dir/bad_case.toml" <<'TOML'
[validation]
steps = 2
configurations = ["none"]

[[validation.cases]]
name = "no_such_coordinate"
kind = "coordinate"
coordinate = "q.q_elbow"
delta = 0.1
TOML
"$gait" validate "$rabbit" --campaign "$out_dir/bad_case.toml" >/dev/null 2>&1; rc=$?
[ "$rc" -eq 78 ] || fail "unknown coordinate in a case: exit $rc, expected 78"
printf '[validation]\nsteps = 0\n' >"$out_dir/bad_steps.toml"
"$gait" validate "$rabbit" --campaign "$out_dir/bad_steps.toml" >/dev/null 2>&1; rc=$?
[ "$rc" -eq 65 ] || fail "steps = 0 in a campaign file: exit $rc, expected 65"
"$gait" validate "$rabbit" --campaign "$out_dir/campaign.toml" --configurations gamma >/dev/null 2>&1; rc=$?
[ "$rc" -eq 78 ] || fail "Gamma^gamma without a law: exit $rc, expected 78"
"$gait" validate "$rabbit" --campaign "$out_dir/missing.toml" >/dev/null 2>&1; rc=$?
[ "$rc" -eq 66 ] || fail "missing campaign file: exit $rc, expected 66"
echo "PASS"
