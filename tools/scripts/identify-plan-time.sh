#!/usr/bin/env bash
# hopper-planner's plan time with the online estimator (--identify on, from a wrong friction)
# against without it, in real time: RUNS `hopper run --realtime --controller ff` of HOPS hops
# each way; prints per run hopperd's plan fallbacks and deadline misses, the planner's solve
# p50/p99, touchdown sample received → plan published p99, the touchdown's release → plan
# published p50/p99, the estimator's time per sample p99 and the largest rebuild on a changed
# estimate (µs), and the AE. The plan deadline is hopperd.toml's plan_deadline_s (2 ms).
#
#   tools/scripts/identify-plan-time.sh [RUNS (3)] [HOPS (30)]
#
# Real-time figures on a shared VM, so a script, not a pass/fail test. Needs root for SCHED_FIFO
# (without it the children run at normal priority, and say so).
set -euo pipefail

RUNS="${1:-3}"
HOPS="${2:-30}"
case "$RUNS$HOPS" in *[!0-9]*) echo "identify-plan-time: arguments must be integers" >&2; exit 2 ;; esac
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
BIN="${CARGO_TARGET_DIR:-$ROOT/target}/release"
(cd "$ROOT" && cargo build --release -q -p tools --bin hopper -p plant-sim -p daemon -p planner --bins)
OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT

# The robustness grid's far corner (f1 1.75 N, b1 30 N·s/m), γ Hopper C's.
cat >"$OUT/wrong.toml" <<TOML
format_version = 1
saved_unix_s = 0.0
gamma_n_per_a = 51.1
b1_n_s_per_m = 30.0
f1_n = 1.75
gamma_std_n_per_a = 0.0
b1_std_n_s_per_m = 0.0
f1_std_n = 0.0
windows = 0
TOML

field() { grep -o "\"$2\":[^,}]*" "$1" | tail -1 | cut -d: -f2; }

printf '%-4s %-9s %9s %6s %9s %9s %10s %9s %9s %11s %10s %8s\n' run identify fallbacks misses \
    solve_p50 solve_p99 turnaround lat_p50 lat_p99 ident_p99 rebuild ae_pct
for ((i = 1; i <= RUNS; i++)); do
    for mode in on off; do
        tag="$mode$i"
        export HOPPER_IPC_PREFIX="identplan-$$-$tag"
        args=(--identify "$mode")
        [[ $mode == on ]] && args+=(--model-file "$OUT/wrong.toml")
        if ! "$BIN/hopper" run --no-build --realtime --controller ff --bus "shm:identplan-$$-$tag" \
            --hops "$HOPS" --json "${args[@]}" >"$OUT/$tag.json" 2>"$OUT/$tag.err"; then
            # A run that faulted (this VM's stalls can trip hopperd's checks) is said, not hidden.
            printf '%-4s %-9s failed: %s\n' "$i" "$mode" "$(grep -o 'fault: [^(]*' "$OUT/$tag.err" | head -1)"
            continue
        fi
        f="$OUT/$tag.json"
        printf '%-4s %-9s %9s %6s %9s %9s %10s %9s %9s %11s %10s %8.3f\n' "$i" "$mode" \
            "$(field "$f" plan_fallbacks)" "$(field "$f" deadline_misses)" \
            "$(field "$f" planner_solve_p50_us)" "$(field "$f" planner_solve_p99_us)" \
            "$(field "$f" planner_turnaround_p99_us)" "$(field "$f" planner_plan_latency_p50_us)" \
            "$(field "$f" planner_plan_latency_p99_us)" "$(field "$f" planner_identify_p99_us)" \
            "$(field "$f" planner_rebuild_max_us)" "$(field "$f" ae_pct)"
    done
done
