#!/usr/bin/env bash
# The realism ablation: AE (%) and SSE of FF, EFL and FF+EFL on the base apex schedule with each
# effect of a realism profile alone, all of them, and none, as a Markdown table (the README's and
# docs/realism.md's). The profile's nominal robot; its other sections are switched off by
# rewriting their `enabled` lines into temporary copies.
#
#   tools/scripts/realism-ablation.sh [PROFILE] [HOPPER]
#
# PROFILE defaults to config/realism/robot.toml, HOPPER to target/release/hopper (build it with
# `cargo build --release -p tools --bin hopper`). STUDY_ARGS adds arguments to every `study apex`
# (e.g. STUDY_ARGS=--no-observer: the controllers on the drives' estimates as they come).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
profile=${1:-config/realism/robot.toml}
hopper=${2:-target/release/hopper}
[[ -x $hopper ]] || { echo "realism-ablation.sh: no $hopper (build it first)" >&2; exit 2; }
[[ -f $profile ]] || { echo "realism-ablation.sh: no profile $profile" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# A copy of the profile with only the sections named in $2 (space-separated) enabled.
only() {
    python3 - "$profile" "$1" "$2" <<'PY'
import re, sys
src, out, keep = sys.argv[1], sys.argv[2], sys.argv[3].split()
section, lines = None, []
for line in open(src).read().splitlines():
    m = re.match(r'\[(\w+)\]', line)
    if m:
        section = m.group(1)
    if re.match(r'enabled\s*=', line):
        line = 'enabled = ' + ('true' if section in keep else 'false')
    lines.append(line)
open(out, 'w').write('\n'.join(lines) + '\n')
PY
}

cell() { # <profile> <controller>: "AE / SSE (fallbacks)"
    # shellcheck disable=SC2086 # STUDY_ARGS is a list of words
    "$hopper" study apex --controller "$2" --realism "$1" ${STUDY_ARGS:-} --json --out "$tmp/out" 2>/dev/null |
        tail -n 1 | python3 -c "
import json, sys
d = json.loads(sys.stdin.read())
fb = f' ({d[\"plan_fallbacks\"]} fallbacks)' if d['plan_fallbacks'] else ''
print(f'{d[\"ae_pct\"]:.3g} / {d[\"sse\"]:.3g}{fb}')"
}

echo "| effects on | FF: AE % / SSE | EFL: AE % / SSE | FF+EFL: AE % / SSE |"
echo "|---|---|---|---|"
rows=("none:" "drive:drive" "sensing:sensing" "timing:timing" "plant:plant" "ground:ground"
    "all:drive sensing timing plant ground")
for row in "${rows[@]}"; do
    name=${row%%:*}
    only "$tmp/p.toml" "${row#*:}"
    printf '| %s |' "$name"
    for c in ff efl ffefl; do printf ' %s |' "$(cell "$tmp/p.toml" "$c")"; done
    echo
done
