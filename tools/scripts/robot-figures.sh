#!/usr/bin/env bash
# The README's figures on a realism profile, measured in one go and printed as Markdown: the apex
# study per controller, tracking, the planar study, the Monte Carlo study, and the stack in
# lock-step against the in-process study (the realism issue's 0.1 pp comparison).
#
#   tools/scripts/robot-figures.sh [PROFILE] [HOPPER_BIN_DIR]
#
# PROFILE defaults to `robot` (the embedded config/realism/robot.toml), HOPPER_BIN_DIR to
# target/release (hopper, hopperd, hopper-planner and hopper-sim: `cargo build --release -p tools
# -p daemon -p planner -p plant-sim --bins`). ROBUSTNESS=1 adds the 36 × 31 robustness grids
# (minutes per controller); ROBOTS sets the Monte Carlo size (default 200).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
profile=${1:-robot}
bin=${2:-target/release}
hopper="$bin/hopper"
[[ -x $hopper ]] || { echo "robot-figures.sh: no $hopper (build it first)" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# The JSON last line of a command's stdout.
last() { "$@" 2>/dev/null | tail -n 1; }
field() { python3 -c "import json,sys; d=json.loads(sys.argv[1]); print(d$2)" "$1"; }

echo "## Realism profile: $profile"
echo
# Hops of an apex CSV whose stance reached the 20 A current limit, "n of N".
saturated() {
    python3 -c "
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
print(f\"{sum(float(r['max_current_a']) >= 19.999 for r in rows)} of {len(rows)}\")" "$1"
}

echo "| study | AE % | SSE | fallbacks | hops at the 20 A limit |"
echo "|---|---|---|---|---|"
for c in ff efl ffefl; do
    j=$(last "$hopper" study apex --controller "$c" --realism "$profile" --json --out "$tmp/apex")
    printf '| apex %s | %.3g | %.3g | %s | %s |\n' "$c" "$(field "$j" "['ae_pct']")" \
        "$(field "$j" "['sse']")" "$(field "$j" "['plan_fallbacks']")" \
        "$(saturated "$tmp/apex/apex-$c.csv")"
done
j=$(last "$hopper" study apex --controller efl --efl-jounce-ff --realism "$profile" --json --out "$tmp/apex")
printf '| apex efl --efl-jounce-ff | %.3g | %.3g | %s | %s |\n' "$(field "$j" "['ae_pct']")" \
    "$(field "$j" "['sse']")" "$(field "$j" "['plan_fallbacks']")" \
    "$(saturated "$tmp/apex/apex-efl.csv")"
j=$(last "$hopper" study 2d --realism "$profile" --json --out "$tmp/2d")
printf '| 2d corrected (forward %.2f m/s) | %.3g | | %s | |\n' \
    "$(field "$j" "['mean_forward_speed_m_s']")" "$(field "$j" "['ae_pct']")" \
    "$(field "$j" ".get('plan_fallbacks', 0)")"
j=$(last "$hopper" study tracking --realism "$profile" --json --out "$tmp/tracking")
printf '\ntracking: EFL RMS error %.3g mm, FF next apex %.4f m (reference %.4f m)\n' \
    "$(field "$j" "['efl_rms_error_m'] * 1e3")" "$(field "$j" "['ff_next_apex_m']")" \
    "$(field "$j" "['reference_next_apex_m']")"

echo
echo "| Monte Carlo, ${ROBOTS:-200} robots | AE median % | p95 % | max % | SSE p95 | s |"
echo "|---|---|---|---|---|---|"
for c in ff efl ffefl; do
    j=$(last "$hopper" study montecarlo --robots "${ROBOTS:-200}" --controller "$c" \
        --realism "$profile" --json --out "$tmp/mc")
    printf '| %s | %.3g | %.3g | %.3g | %.3g | %.1f |\n' "$c" "$(field "$j" "['ae_median_pct']")" \
        "$(field "$j" "['ae_p95_pct']")" "$(field "$j" "['ae_max_pct']")" \
        "$(field "$j" "['sse_p95']")" "$(field "$j" "['elapsed_s']")"
done

echo
echo "| the stack in lock-step, 37 hops | in process AE % | stack AE % | apart (pp) |"
echo "|---|---|---|---|"
for c in ff efl ffefl; do
    a=$(last "$hopper" study apex --controller "$c" --realism "$profile" --json --out "$tmp/apex")
    s=$(HOPPER_BIN_DIR=$bin last "$hopper" run --no-build --hops 37 --controller "$c" \
        --realism "$profile" --json)
    python3 - "$c" "$a" "$s" <<'PY'
import json, sys
c, a, s = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
print(f"| {c} | {a['ae_pct']:.2f} | {s['ae_pct']:.2f} | {abs(a['ae_pct'] - s['ae_pct']):.2f} |")
PY
done

if [[ -n ${ROBUSTNESS:-} ]]; then
    echo
    echo "| robustness 36 × 31 | SSE min | max | true | linear-only | s |"
    echo "|---|---|---|---|---|---|"
    for c in ff efl ffefl; do
        j=$(last "$hopper" study robustness --controller "$c" --realism "$profile" --json --out "$tmp/rob")
        printf '| %s | %.3g | %.3g | %.3g | %.3g | %.0f |\n' "$c" "$(field "$j" "['sse_min']")" \
            "$(field "$j" "['sse_max']")" "$(field "$j" "['sse_true']")" \
            "$(field "$j" "['sse_linear_only']")" "$(field "$j" "['elapsed_s']")"
    done
fi
