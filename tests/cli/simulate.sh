#!/usr/bin/env bash
# gait simulate: summary (human-readable and JSON with the documented keys, checked against each
# other), perturbations, trajectory files (.csv, .h5) and the round trip through a gait table,
# falls, the run with the outer loop Gamma^beta, and the exit codes. Run by CTest as
#   bash simulate.sh GAIT_EXE SOURCE_DIR BINARY_DIR
set -u
gait="$1"
src="$2"
fail() { echo "FAIL: $*"; exit 1; }
problem="$src/problems/mabel_running.toml"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

human=$("$gait" simulate "$problem" --steps 2) || fail "simulate exited $?"
grep -q "steps completed   2 of 2" <<<"$human" || fail "human-readable summary: $human"
grep -q "stopped           reached_stop_event" <<<"$human" || fail "human-readable stop reason: $human"
# A domain name longer than the label column still leaves a space before its value.
walking=$("$gait" simulate "$src/problems/rabbit_walking.toml" --steps 1) || fail "simulate RABBIT exited $?"
grep -Eq "^  single_support fraction +100 %$" <<<"$walking" || fail "long domain label: $walking"

json=$("$gait" simulate "$problem" --steps 2 --json -o "$work/run.csv") || fail "simulate --json exited $?"
kicked=$("$gait" simulate "$problem" --steps 2 --json --perturb dq.q_Tor=0.3 beta.torso_offset=0.01) \
  || fail "simulate --perturb exited $?"
"$gait" simulate "$problem" --steps 2 --json -o "$work/run.h5" >/dev/null || fail "simulate -o run.h5 exited $?"
[ -s "$work/run.csv" ] || fail "no CSV written"
[ -s "$work/run.h5" ] || fail "no HDF5 written"
again=$("$gait" simulate "$work/run.h5" --steps 2 --json) || fail "simulating the gait table exited $?"
# A simulated gait table and a designed one share one unit rule (the robot file's: a coordinate
# driving a length is in m, others in rad), for the layout and the start-state parameters.
"$gait" export "$work/run.h5" -f json -o "$work/run.json" || fail "export of the simulated gait table exited $?"
"$gait" export "$src/data/gaits/mabel_running_1.34_cold_start.h5" -f json -o "$work/designed.json" \
  || fail "export of the shipped gait table exited $?"
if command -v python3 >/dev/null 2>&1; then
  python3 - "$work/run.json" "$work/designed.json" <<'PY' || fail "units of the simulated gait table"
import json, sys
run, designed = (json.load(open(a)) for a in sys.argv[1:3])
for key in ["coordinate_names", "coordinate_units", "input_names", "input_units"]:
    assert run["layout"][key] == designed["layout"][key], (key, run["layout"][key], designed["layout"][key])
assert {"m", "rad"} <= set(run["layout"]["coordinate_units"]), run["layout"]["coordinate_units"]
def start_units(table):  # "q.<coordinate>" -> unit, over every phase start
    return {p["name"].split(".", 2)[2]: p["unit"] for p in table["parameters"] if p["name"].startswith("start.")}
assert start_units(run) and start_units(run) == start_units(designed), (start_units(run), start_units(designed))
# The same stick figure as a designed table's, with the points' paths in every segment.
for key in ["stick_point_names", "stick_links"]:
    assert run["layout"][key] == designed["layout"][key], (key, run["layout"][key], designed["layout"][key])
points = len(run["layout"]["stick_point_names"])
for segment in run["trajectories"]:
    assert len(segment["stick_x"]) == len(segment["t"]) and len(segment["stick_x"][0]) == points, segment["name"]
PY
fi
"$gait" plot "$work/run.h5" -w stick -s 1 -o "$work/run_stick.svg" || fail "stick figures of the simulated gait table exited $?"
"$gait" simulate "$problem" --perturb dq.q_Tor=-3 --json >"$work/fall.json"; rc=$?
[ $rc -eq 1 ] || fail "a fall should exit 1, got $rc"

if command -v python3 >/dev/null 2>&1; then
  python3 - "$json" "$kicked" "$again" "$work/fall.json" "$work/run.csv" <<'PY' || fail "JSON/CSV checks"
import csv, json, math, sys
o, kicked, again = (json.loads(a) for a in sys.argv[1:4])
fall = json.load(open(sys.argv[4]))
keys = ["input", "controller", "correction_polynomials", "steps_requested", "steps_completed", "completed",
        "stop_reason", "terminal_reason", "message", "final_time", "final_domain", "events", "average_speed",
        "mean_step_length", "mean_step_time", "step_lengths", "step_times", "time_fractions", "effort", "output"]
for k in keys:
    assert k in o, "missing key " + k
assert o["completed"] and o["steps_completed"] == 2 and o["stop_reason"] == "reached_stop_event", o
assert len(o["step_lengths"]) == 2 and len(o["step_times"]) == 2
# The summary numbers follow from each other: the run ends at the second touchdown.
T, L = o["final_time"], sum(o["step_lengths"])
assert abs(sum(o["step_times"]) - T) < 1e-9 * T, (o["step_times"], T)
assert abs(o["average_speed"] * T - L) < 1e-9 * L
assert abs(o["mean_step_length"] * 2 - L) < 1e-9 * L
assert abs(sum(o["time_fractions"].values()) - 1.0) < 1e-9
assert 0.5 < o["time_fractions"]["stance"] < 0.9, o["time_fractions"]
assert o["events"] == 6, o["events"]  # per step: subphase switch, liftoff, touchdown
assert o["effort"] > 0
# A perturbation changes the run; the gait table reproduces it.
assert abs(kicked["average_speed"] - o["average_speed"]) > 1e-4
assert again["completed"] and abs(again["average_speed"] - o["average_speed"]) < 1e-6 * o["average_speed"], again
assert abs(again["final_time"] - T) < 1e-6
# A backward torso kick is a fall, reported as a result.
assert not fall["completed"] and fall["stop_reason"] == "terminal_guard", fall
assert fall["terminal_reason"].startswith("fall:"), fall["terminal_reason"]
# The CSV: time, domain, the state and the output channels; time never decreases.
rows = list(csv.reader(open(sys.argv[5])))
header, data = rows[0], rows[1:]
assert header[:3] == ["t", "domain", "q.q_LA_st"], header[:3]
assert "u.u_LA_st" in header and "lambda.toe_st.z" in header
assert len(data) > 100
t = [float(r[0]) for r in data]
assert all(b >= a for a, b in zip(t, t[1:])) and abs(t[-1] - T) < 1e-9
assert {r[1] for r in data} == {"stance_compression", "stance_decompression", "flight"}
PY
else
  echo "note: python3 not found, JSON checks skipped"
  grep -q '"steps_completed": 2' <<<"$json" || fail "JSON: $json"
fi

# With the outer loop: the shipped cold-start gait, whose inner loop alone is unstable (rho = 31.8,
# docs/stability.md), runs from its periodic orbit on section sc_sd with Gamma^beta, which brings
# a torso-rate kick back to the orbit; the CSV holds the whole run.
table="$src/data/gaits/mabel_running_1.34_cold_start.h5"
outer=$("$gait" simulate "$table" --steps 6 --outer-loop beta --json -o "$work/outer.csv") \
  || fail "simulate --outer-loop beta exited $?"
outer_kicked=$("$gait" simulate "$table" --steps 10 --outer-loop beta --perturb dq.q_Tor=0.002 --json -o "$work/outer.h5") \
  || fail "simulate --outer-loop beta --perturb exited $?"
# The run's gait table reads back: the gait alone, and with the gain the run designed and stored.
"$gait" export "$work/outer.h5" -f json -o "$work/outer.json" || fail "export of the outer-loop gait table exited $?"
again=$("$gait" simulate "$work/outer.h5" --steps 1 --json) || fail "simulating the outer-loop gait table exited $?"
again_outer=$("$gait" simulate "$work/outer.h5" --steps 2 --outer-loop beta --json) \
  || fail "simulating the outer-loop gait table with Gamma^beta exited $?"
if command -v python3 >/dev/null 2>&1; then
  python3 - "$outer" "$outer_kicked" "$work/outer.csv" "$work/outer.json" "$again" "$again_outer" <<'PY' || fail "outer-loop JSON/CSV/table checks"
import csv, json, sys
o, kicked = json.loads(sys.argv[1]), json.loads(sys.argv[2])
table, again, again_outer = json.load(open(sys.argv[4])), json.loads(sys.argv[5]), json.loads(sys.argv[6])
metrics = {m["name"]: m["value"] for m in table["metrics"]}
assert metrics["run.steps_completed"] == 10 and metrics["run.converged"] == 1 and metrics["run.fell"] == 0, metrics
assert abs(metrics["run.final_deviation"] - kicked["deviations"][-1]) < 1e-15, metrics
assert abs(metrics["run.simulated_time"] - kicked["simulated_time"]) < 1e-12, metrics
# The trajectory is the run's: it starts at 0 and ends at the tenth section crossing.
segments = table["trajectories"]
assert segments[0]["t"][0] == 0 and abs(segments[-1]["t"][-1] - kicked["simulated_time"]) < 1e-9
assert all(len(s["u"]) == len(s["t"]) and len(s["u"][0]) == 4 for s in segments)
assert "K" in table["lqr"] and again_outer["beta_gain"] == "stored", again_outer["beta_gain"]
# The per-step record: the table's run.step_<k>.* metrics are the JSON's deviations and betas; the
# beta that Gamma^beta applies reacts to the kick and dies away with the deviation.
betas = kicked["betas"]
assert len(betas) == 10 and kicked["gammas"] == [], (len(betas), kicked["gammas"])
assert all(metrics["run.step_%d.deviation" % k] == d for k, d in enumerate(kicked["deviations"])), metrics
assert all(metrics["run.step_%d.%s" % (k + 1, name)] == value for k, b in enumerate(betas) for name, value in b.items())
assert "beta.torso_offset" in betas[0] and max(abs(v) for v in betas[0].values()) > 1e-4, betas[0]
assert max(abs(v) for v in betas[-1].values()) < 0.1 * max(abs(v) for v in betas[0].values()), (betas[0], betas[-1])
assert again_outer["outcome"] == "converged" and max(again_outer["deviations"]) < 1e-4, again_outer
assert again["steps_completed"] == 1 and abs(again["average_speed"] - 1.34) < 0.0134, again
assert o["outer_loops"] == "beta" and o["section"] == "sc_sd", o
assert o["completed"] and o["steps_completed"] == 6 and o["outcome"] == "converged", o
# Started on the fixed point, it stays there: every section crossing within 1e-4 of it.
assert len(o["deviations"]) == 7 and o["deviations"][0] == 0 and max(o["deviations"]) < 1e-4, o["deviations"]
assert abs(o["average_speed"] - 1.34) < 0.0134, o["average_speed"]
T = sum(o["step_times"])
assert abs(o["simulated_time"] - T) < 1e-12 * T
# A kick of 0.002 rad/s in the torso rate decays to below 1e-4 within ten steps.
d = kicked["deviations"]
assert kicked["completed"] and abs(d[0] - 0.002) < 1e-12, d
assert max(d[-3:]) < 1e-4 and kicked["outcome"] == "converged", d
rows = list(csv.reader(open(sys.argv[3])))
header, data = rows[0], rows[1:]
assert header[:3] == ["t", "domain", "q.q_LA_st"] and not any(h.startswith("acc.") for h in header), header
assert "u.u_LA_st" in header
t = [float(r[0]) for r in data]
assert all(b >= a for a, b in zip(t, t[1:])) and abs(t[-1] - T) < 1e-9, (t[-1], T)
assert {r[1] for r in data} == {"stance_compression", "stance_decompression", "flight"}
PY
fi
"$gait" simulate "$table" --outer-loop beta --perturb dq.no_such=1 >/dev/null 2>&1; rc=$?
[ $rc -eq 64 ] || fail "outer loop, unknown local coordinate: expected 64, got $rc"
"$gait" simulate "$table" --outer-loop beta -o "$work/outer.txt" >/dev/null 2>&1; rc=$?
[ $rc -eq 64 ] || fail "outer loop, .txt output: expected 64, got $rc"
"$gait" simulate "$table" --outer-loop sideways >/dev/null 2>&1; rc=$?
[ $rc -eq 64 ] || fail "unknown outer loop: expected 64, got $rc"
"$gait" simulate "$table" --outer-loop beta --controller pd >/dev/null 2>&1; rc=$?
[ $rc -eq 64 ] || fail "outer loop with --controller: expected 64, got $rc"

# Exit codes: 64 bad option or perturbation, 66 missing file, 65 bad problem or gait table.
"$gait" simulate "$problem" --bogus >/dev/null 2>&1; rc=$?
[ $rc -eq 64 ] || fail "unknown option: expected 64, got $rc"
"$gait" simulate "$problem" --steps 0 >/dev/null 2>&1; rc=$?
[ $rc -eq 64 ] || fail "--steps 0: expected 64, got $rc"
"$gait" simulate "$problem" --perturb no_such_entry=1 >/dev/null 2>&1; rc=$?
[ $rc -eq 64 ] || fail "unknown perturbation: expected 64, got $rc"
"$gait" simulate "$problem" --perturb dq.q_Tor=fast >/dev/null 2>&1; rc=$?
[ $rc -eq 64 ] || fail "perturbation value: expected 64, got $rc"
"$gait" simulate "$problem" --controller no_such_law >/dev/null 2>&1; rc=$?
[ $rc -eq 64 ] || fail "unknown controller: expected 64, got $rc"
"$gait" simulate "$problem" --controller pd --no-correction --rtol 1e-6 --atol 1e-8 >/dev/null 2>&1 \
  || fail "pd without correction polynomials exited $?"
"$gait" simulate "$src/problems/no_such_problem.toml" >/dev/null 2>&1; rc=$?
[ $rc -eq 66 ] || fail "missing problem: expected 66, got $rc"
"$gait" simulate "$work/no_such_gait.h5" >/dev/null 2>&1; rc=$?
[ $rc -eq 66 ] || fail "missing gait table: expected 66, got $rc"
mkdir -p "$work/problems"
sed 's/^epsilon = 0.05 .*/epsilon = "fast"/' "$problem" >"$work/problems/bad.toml"
sed -i "s|^file = \"../data/robots/mabel.toml\"|file = \"$src/data/robots/mabel.toml\"|" "$work/problems/bad.toml"
err=$("$gait" simulate "$work/problems/bad.toml" 2>&1 >/dev/null); rc=$?
[ $rc -eq 65 ] || fail "bad problem: expected 65, got $rc ($err)"
grep -q "epsilon" <<<"$err" || fail "bad problem: the message does not name the key: $err"
echo "not HDF5" >"$work/bad.h5"
"$gait" simulate "$work/bad.h5" >/dev/null 2>&1; rc=$?
[ $rc -eq 65 ] || fail "bad gait table: expected 65, got $rc"
"$gait" simulate "$problem" -o "$work/run.txt" >/dev/null 2>&1; rc=$?
[ $rc -eq 64 ] || fail "bad output extension: expected 64, got $rc"
echo "ok"
