#!/usr/bin/env bash
# Does attaching tools disturb hopperd in real time? Pairs of real-time `hopper run`s, one left
# alone and one with `hopper tap --json --count 1` attaching and detaching ATTACHES times while it
# hops; prints each run's deadline misses, wake-up p99/max and AE, then the totals of both kinds.
#
#   tools/scripts/tap-attach-realtime.sh [PAIRS (3)] [HOPS (15)] [ATTACHES (100)]
#
# (tools/tests/diag_cli.rs checks the same 100 attaches in lock-step, where no deadline can be
# missed, for lost samples and faults; this is the real-time figure, from a script because this
# shared VM's stalls make a miss count unfit for a pass/fail test.) Needs root for SCHED_FIFO.
set -euo pipefail

PAIRS="${1:-3}"
HOPS="${2:-15}"
ATTACHES="${3:-100}"
case "$PAIRS$HOPS$ATTACHES" in *[!0-9]*) echo "tap-attach-realtime: arguments must be integers" >&2; exit 2 ;; esac
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
BIN="${CARGO_TARGET_DIR:-$ROOT/target}/release"
(cd "$ROOT" && cargo build --release -q -p tools --bin hopper -p plant-sim -p daemon -p planner --bins)
OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT

field() { grep -o "\"$2\":[^,}]*" "$1" | tail -1 | cut -d: -f2; }

# one_run TAG ATTACH(0|1): prints "attaches misses wakeup_p99_us wakeup_max_us ae_pct"
one_run() {
    local tag="$1" attach="$2" n=0
    export HOPPER_IPC_PREFIX="tapattach-$$-$tag"
    "$BIN/hopper" run --no-build --realtime --bus "shm:tapattach-$$-$tag" --hops "$HOPS" --json \
        >"$OUT/$tag.json" 2>"$OUT/$tag.err" &
    local run=$!
    if [[ $attach == 1 ]]; then
        sleep 1.5 # the stack starts and arms
        while ((n < ATTACHES)) && kill -0 "$run" 2>/dev/null; do
            "$BIN/hopper" tap --json --count 1 >/dev/null 2>&1 && n=$((n + 1))
        done
    fi
    wait "$run" || { echo "tap-attach-realtime: hopper run failed:" >&2; tail "$OUT/$tag.err" >&2; exit 1; }
    echo "$n $(field "$OUT/$tag.json" deadline_misses) $(field "$OUT/$tag.json" wakeup_p99_us)" \
         "$(field "$OUT/$tag.json" wakeup_max_us) $(field "$OUT/$tag.json" ae_pct)"
}

printf '%-6s %-8s %8s %7s %10s %10s %9s\n' pair kind attaches misses p99_us max_us ae_pct
declare -A misses=([alone]=0 [tapped]=0)
for ((i = 1; i <= PAIRS; i++)); do
    for kind in alone tapped; do
        read -r n m p99 max ae < <(one_run "$kind$i" "$([[ $kind == tapped ]] && echo 1 || echo 0)")
        printf '%-6s %-8s %8s %7s %10s %10.1f %9.4f\n' "$i" "$kind" "$n" "$m" "$p99" "$max" "$ae"
        misses[$kind]=$((misses[$kind] + m))
    done
done
echo "deadline misses over $PAIRS runs of $HOPS hops: alone ${misses[alone]}, with $ATTACHES attaches each ${misses[tapped]}"
