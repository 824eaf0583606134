#!/usr/bin/env bash
# Issue 13's ablation of the controllers' measures: AE (%) / SSE of FF, EFL and FF+EFL on the
# base apex schedule of a realism profile, with the defaults and with each measure switched off
# (or, for a measure that is off by default, on) in turn, as a Markdown table (docs/realism.md's).
#
#   tools/scripts/measure-ablation.sh [PROFILE] [HOPPER]
#
# PROFILE defaults to config/realism/robot.toml, HOPPER to target/release/hopper (build it with
# `cargo build --release -p tools --bin hopper`).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
profile=${1:-config/realism/robot.toml}
hopper=${2:-target/release/hopper}
[[ -x $hopper ]] || { echo "measure-ablation.sh: no $hopper (build it first)" >&2; exit 2; }
[[ -f $profile ]] || { echo "measure-ablation.sh: no profile $profile" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

cell() { # <controller> <args...>: "AE / SSE (fallbacks)"
    local c=$1
    shift
    "$hopper" study apex --controller "$c" --realism "$profile" "$@" --json --out "$tmp/out" 2>/dev/null |
        tail -n 1 | python3 -c "
import json, sys
d = json.loads(sys.stdin.read())
fb = f' ({d[\"plan_fallbacks\"]} fallbacks)' if d['plan_fallbacks'] else ''
print(f'{d[\"ae_pct\"]:.3g} / {d[\"sse\"]:.3g}{fb}')"
}

echo "| measure | FF: AE % / SSE | EFL: AE % / SSE | FF+EFL: AE % / SSE |"
echo "|---|---|---|---|"
rows=("the defaults:"
    "no state observer:--no-observer"
    "the learned foot sink beside the trim:--learn-sink"
    "no apex trim:--no-trim-apex"
    "one-shot FF (no receding):--ff one-shot"
    "receding FF under the EFL too:--ff receding"
    "fourth-order EFL (the paper's):--efl-order 4"
    "FF on the lagged current:--ff-current-loop on"
    "latency compensation 0.5 ms:--predict-ahead-ms 0.5")
for row in "${rows[@]}"; do
    name=${row%%:*}
    # shellcheck disable=SC2206 # the row's arguments are words
    args=(${row#*:})
    printf '| %s |' "$name"
    for c in ff efl ffefl; do printf ' %s |' "$(cell "$c" "${args[@]}")"; done
    echo
done
