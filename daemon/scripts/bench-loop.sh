#!/usr/bin/env bash
# hopperd's real loop next to cyclictest, on the same core at the same priority.
#
#   daemon/scripts/bench-loop.sh [SECONDS (60)] [CORE (rt.core = 1)] [PRIORITY (rt.priority = 80)]
#
# 1. hopper-sim --realtime (SCHED_FIFO 70, core 0) and the real hopperd (RT: pinned to CORE,
#    SCHED_FIFO PRIORITY, mlockall, /dev/cpu_dma_latency 0) over shm for SECONDS at 1 kHz;
#    hopper-planner too if it has been built. hopperd prints its --stats-json line: wake-up
#    latency p50/p99/p99.9/max, cycle compute time p50/p99/max, deadline misses, plan latency.
# 2. cyclictest -m -p<PRIORITY> -a<CORE> -i1000 for the same number of wake-ups, with hopper-sim
#    (and the planner) still running, so both see the same background load.
# Both percentiles are nearest rank on 1 µs bins, reported as the bin's upper edge.
# Needs root (or CAP_SYS_NICE + CAP_IPC_LOCK); installs Debian's rt-tests if cyclictest is missing.
set -euo pipefail

SECONDS_RUN="${1:-60}"
CORE="${2:-1}"
PRIO="${3:-80}"
LOOPS=$((SECONDS_RUN * 1000))
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
BIN="$TARGET/release"
case "$SECONDS_RUN$CORE$PRIO" in *[!0-9]*) echo "bench-loop: arguments must be integers" >&2; exit 2 ;; esac

if ! command -v cyclictest >/dev/null; then
    echo "bench-loop: installing rt-tests (cyclictest)" >&2
    apt-get install -y rt-tests >/dev/null
fi
(cd "$ROOT" && cargo build --release -q -j2 -p daemon -p plant-sim --bins)

NAME="bench$$"
CFG="$(mktemp -d)"
trap 'kill $SIM ${PLANNER:-} 2>/dev/null || true; rm -rf "$CFG"' EXIT
# The config with the requested core and priority; stale_encoder_cycles and the heartbeat limit
# raised so that a VM stall of the simulator does not end the hopping (this measures the loop, not
# the safety checks).
sed -e "s/^core = .*/core = $CORE/" -e "s/^priority = .*/priority = $PRIO/" \
    -e "s/^stale_encoder_cycles = .*/stale_encoder_cycles = 1000/" \
    -e "s/^stale_heartbeat_periods = .*/stale_heartbeat_periods = 100/" \
    "$ROOT/config/hopperd.toml" >"$CFG/hopperd.toml"
cp "$ROOT/config/hopper-c.toml" "$ROOT/config/can.toml" "$CFG/"
export HOPPER_IPC_PREFIX="$NAME" IOX2_LOG_LEVEL=Error

taskset -c 0 "$BIN/hopper-sim" --bus "shm:$NAME" --realtime --rt-priority 70 --seed 1 \
    --start-apex-m 0.634 2>"$CFG/sim.err" &
SIM=$!
if [[ -x "$BIN/hopper-planner" ]]; then
    taskset -c 0 "$BIN/hopper-planner" --config "$CFG/hopperd.toml" >/dev/null 2>"$CFG/planner.err" &
    PLANNER=$!
fi
sleep 0.5
echo "== hopperd --bus shm:$NAME --arm --stats-json (${SECONDS_RUN} s, core ${CORE}, SCHED_FIFO ${PRIO}; planner: ${PLANNER:+yes}${PLANNER:-no}) =="
OURS="$("$BIN/hopperd" --config "$CFG/hopperd.toml" --bus "shm:$NAME" --arm --stats-json \
    --max-cycles "$LOOPS" --schedule "$ROOT/config/study-apex.toml" 2>"$CFG/hopperd.err" | tail -n 1)"
cat "$CFG/hopperd.err" >&2
echo "$OURS"

# hopper-sim (and the planner) keep running: cyclictest measures under the same background load.
echo "== cyclictest -m -p${PRIO} -a${CORE} -i1000 -l${LOOPS} -q -h1000 (hopper-sim still running) =="
CT_OUT="$(cyclictest -m -p"$PRIO" -a"$CORE" -i1000 -l"$LOOPS" -q -h1000)"
CT="$(awk '
    /^[0-9]+[ \t]+[0-9]+/ { bin[$1 + 0] = $2 + 0; if ($1 + 1 > nb) nb = $1 + 1 }
    /^# Total:/ { total = $3 + 0 }
    /^# Min Latencies:/ { min = $4 + 0 }
    /^# Max Latencies:/ { max = $4 + 0 }
    /^# Histogram Overflows:/ { over = $4 + 0 }
    function pct(q,   rank, seen, i) {
        rank = int(q * total); if (rank < q * total) rank++; if (rank < 1) rank = 1
        seen = 0
        for (i = 0; i < nb; i++) { seen += bin[i]; if (seen >= rank) return (i + 1 < max ? i + 1 : max) }
        return max
    }
    END { total += over; printf "%d %d %d %d %d %d %d\n", total, min, pct(0.5), pct(0.99), pct(0.999), max, over }
' <<<"$CT_OUT")"
read -r CT_N CT_MIN CT_P50 CT_P99 CT_P999 CT_MAX CT_OVER <<<"$CT"

field() { sed -n "s/.*\"$1\":\([^,}]*\).*/\1/p" <<<"$OURS"; }
echo
echo "== wake-up latency, ${SECONDS_RUN} s at 1 kHz on core ${CORE}, SCHED_FIFO ${PRIO} (µs) =="
printf '%-12s %9s %9s %9s %9s %9s %9s\n' "" wake-ups p50 p99 p99.9 max ">1ms"
printf '%-12s %9s %9s %9s %9s %9s %9s\n' hopperd "$(field cycles)" "$(field wakeup_p50_us)" \
    "$(field wakeup_p99_us)" "$(field wakeup_p999_us)" "$(field wakeup_max_us)" "$(field wakeup_over_1ms)"
printf '%-12s %9s %9s %9s %9s %9s %9s\n' cyclictest "$CT_N" "$CT_P50" "$CT_P99" "$CT_P999" "$CT_MAX" "$CT_OVER"
echo "hopperd cycle compute (wake-up to end of work, µs): p50 $(field compute_p50_us) p99 $(field compute_p99_us) p99.9 $(field compute_p999_us) max $(field compute_max_us)"
echo "hopperd deadline misses $(field deadline_misses) (skipped releases $(field skipped_releases)); plans applied $(field plans_applied), fallbacks $(field plan_fallbacks), plan latency max $(field plan_latency_max_ms) ms mean $(field plan_latency_mean_ms) ms; faults $(field faults)"
echo "{\"tool\":\"cyclictest\",\"samples\":$CT_N,\"min_us\":$CT_MIN,\"p50_us\":$CT_P50,\"p99_us\":$CT_P99,\"p999_us\":$CT_P999,\"max_us\":$CT_MAX,\"overflow\":$CT_OVER}"
