#!/usr/bin/env bash
# Writes every study figure and the stack's AE into one folder, so that two builds can be compared
# byte for byte (`diff -r A B`): the check that a refactor changed no number.
#
#   tools/scripts/figures.sh OUT_DIR [HOPPER_BIN_DIR]
#
# HOPPER_BIN_DIR (default target/release) holds hopper, hopperd, hopper-planner and hopper-sim, built
# with `cargo build --release -p tools -p daemon -p planner -p plant-sim --bins`. FIGURES_STACK_ONLY=1
# runs only the two lock-step stack runs. The stack's JSON
# lines keep only the fields that do not depend on when the run stops (hops, AE, fallbacks; the cycle
# count and the mean forward speed do, by a cycle or so) and the per-hop table.
#
# Every run is on REALISM (default `ideal`, the paper's idealised robot, whose figures must not
# change; FIGURES_REALISM=robot writes the realistic ones, the default of every command).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
out=${1:?usage: figures.sh OUT_DIR [HOPPER_BIN_DIR]}
bin=${2:-target/release}
hopper="$bin/hopper"
realism=${FIGURES_REALISM:-ideal}
[[ -x $hopper ]] || { echo "figures.sh: no $hopper (build it first)" >&2; exit 2; }
mkdir -p "$out"
out=$(cd "$out" && pwd)

step() { printf '[figures] %s\n' "$*" >&2; }
# The last line of a command's stdout (its JSON summary), into a file.
# Wall-clock fields (elapsed_s) are dropped: they differ from run to run.
last_json() {
    local f=$1; shift
    "$@" | tail -n 1 | python3 -c "
import json, sys
d = json.loads(sys.stdin.read())
print(json.dumps({k: v for k, v in d.items() if k != 'elapsed_s'}, sort_keys=True))" >"$out/$f"
}

if [[ -z ${FIGURES_STACK_ONLY:-} ]]; then
for c in ff efl ffefl; do
    step "study apex --controller $c"
    last_json "apex-$c.json" "$hopper" study apex --controller "$c" --realism "$realism" --json --out "$out/apex-$c"
    step "study robustness --controller $c"
    last_json "robustness-$c.json" "$hopper" study robustness --controller "$c" --realism "$realism" --json --out "$out/robustness-$c"
done
step "study apex --controller efl --efl-jounce-ff"
last_json apex-efl-jounce.json "$hopper" study apex --controller efl --efl-jounce-ff --realism "$realism" --json --out "$out/apex-efl-jounce"
step "study reach"
last_json reach.json "$hopper" study reach --json --out "$out/reach"
step "study tracking"
last_json tracking.json "$hopper" study tracking --realism "$realism" --json --out "$out/tracking"
for m in naive paper corrected; do
    step "study 2d --$m"
    last_json "2d-$m.json" "$hopper" study 2d "--$m" --realism "$realism" --json --out "$out/2d-$m"
done
step "model stance / trajectory"
"$hopper" model stance --json >"$out/model-stance.txt"
"$hopper" model stance --solver numeric --json >"$out/model-stance-numeric.txt"
"$hopper" model trajectory --csv "$out/model-trajectory.csv" >/dev/null
"$hopper" model trajectory --solver numeric --csv "$out/model-trajectory-numeric.csv" >/dev/null
fi

# The stack in lock-step: only what does not depend on the wall clock.
run_stack() {
    local name=$1; shift
    step "hopper run $*"
    HOPPER_BIN_DIR=$bin "$hopper" run --no-build --realism "$realism" --json "$@" >"$out/$name.txt"
    tail -n 1 "$out/$name.txt" | python3 -c "
import json, sys
d = json.loads(sys.stdin.read())
keep = ['hops', 'ae_pct', 'plan_fallbacks', 'controller']
print(json.dumps({k: d[k] for k in keep if k in d}, sort_keys=True))" >"$out/$name.json"
    # The per-hop table: every line with a hop number first.
    grep -E '^ *[0-9]+ ' "$out/$name.txt" >"$out/$name-hops.txt" || true
    rm "$out/$name.txt"
}
run_stack run-1d
run_stack run-2d --config config/hopper-2d.toml
step "done: $out"
