#!/usr/bin/env bash
# The main job on the default MABEL running problem. Builds gait (installing the Debian
# dependencies if any is missing) and writes every result under out/ (or the folder given as $1).
# Stages that exist today: the MABEL hybrid model is loaded from data/robots/mabel.toml and
# inspected in stance at a mid-stance state (mass matrix, bias, ground force, q̈, guards,
# post-reset state). The optimise → stability → lqr → validate → export → plot chain is added
# stage by stage as its subcommands land (see the open issues).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-"$here/out"}
jobs=${GAIT_JOBS:-2}
bash "$here/scripts/install-deps.sh"
cmake -S "$here" -B "$here/build" -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$here/build" -j"$jobs" --target gait_cli
gait="$here/build/bin/gait"
robot="$here/data/robots/mabel.toml"
mkdir -p "$out"
"$gait" --version

# Mid-stance state: stance leg near vertical with the spring compressed, swing leg tucked.
q="3.22,6,0.5,2.89,9,0,0.04,0.1,0.93"
dq="0.3,1,-0.5,-0.2,2,0,0.1,1.2,-0.3"
"$gait" model inspect "$robot" --domain stance --q "$q" --dq "$dq" --u 0,0,0,0 --reset spring_stop \
  | tee "$out/mabel_stance_inspect.txt"
"$gait" model inspect "$robot" --domain stance --q "$q" --dq "$dq" --u 0,0,0,0 --reset spring_stop --json \
  > "$out/mabel_stance_inspect.json"
echo "main job: results in $out (mabel_stance_inspect.txt, mabel_stance_inspect.json)"
