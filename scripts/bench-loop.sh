#!/usr/bin/env bash
# Loop wake-up latency of hopperd's RT primitives next to cyclictest on the same core.
#
#   scripts/bench-loop.sh [SECONDS (60)] [CORE (last CPU)] [PRIORITY (80)]
#
# Installs Debian's rt-tests if cyclictest is missing, runs daemon/examples/loop_latency.rs
# (enter_rt + Periodic, 1 kHz) and then `cyclictest -m -p<prio> -a<core> -i1000 -l<N*1000> -q
# -h1000` for the same duration, and prints both side by side. Needs root (or CAP_SYS_NICE +
# CAP_IPC_LOCK). Both percentiles use nearest rank on 1 µs bins, reported as the bin's upper edge.
set -euo pipefail

SECONDS_RUN="${1:-60}"
CORE="${2:-$(($(nproc) - 1))}"
PRIO="${3:-80}"
LOOPS=$((SECONDS_RUN * 1000))
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"

case "$SECONDS_RUN$CORE$PRIO" in *[!0-9]*) echo "bench-loop: arguments must be integers" >&2; exit 2 ;; esac

if ! command -v cyclictest >/dev/null; then
    echo "bench-loop: installing rt-tests (cyclictest)" >&2
    apt-get install -y rt-tests >/dev/null
fi

(cd "$ROOT" && cargo build --release -q -p daemon --example loop_latency)
echo "== loop_latency (${SECONDS_RUN} s, core ${CORE}, SCHED_FIFO ${PRIO}) =="
OURS="$("$TARGET/release/examples/loop_latency" --seconds "$SECONDS_RUN" --core "$CORE" \
    --priority "$PRIO")"
echo "$OURS"
OURS_JSON="$(tail -n 1 <<<"$OURS")"

echo "== cyclictest -m -p${PRIO} -a${CORE} -i1000 -l${LOOPS} -q -h1000 =="
CT_OUT="$(cyclictest -m -p"$PRIO" -a"$CORE" -i1000 -l"$LOOPS" -q -h1000)"
grep '^#' <<<"$CT_OUT" | grep -v -e 'Overflow at cycle' -e '^# Thread' || true
# Histogram lines are "<usec> <count>"; the summary lines start with '#'.
CT="$(awk '
    /^[0-9]+[ \t]+[0-9]+/ { bin[$1 + 0] = $2 + 0; if ($1 + 1 > nb) nb = $1 + 1 }
    /^# Total:/ { total = $3 + 0 }
    /^# Min Latencies:/ { min = $4 + 0 }
    /^# Avg Latencies:/ { avg = $4 + 0 }
    /^# Max Latencies:/ { max = $4 + 0 }
    /^# Histogram Overflows:/ { over = $4 + 0 }
    function pct(q,   rank, seen, i) {
        rank = int(q * total); if (rank < q * total) rank++; if (rank < 1) rank = 1
        seen = 0
        for (i = 0; i < nb; i++) { seen += bin[i]; if (seen >= rank) return (i + 1 < max ? i + 1 : max) }
        return max
    }
    # "# Total" counts the histogram bins only; overflowed samples come on top.
    END { total += over; printf "%d %d %d %d %d %d %d %d\n", total, min, pct(0.5), pct(0.99), pct(0.999), max, avg, over }
' <<<"$CT_OUT")"
read -r CT_N CT_MIN CT_P50 CT_P99 CT_P999 CT_MAX CT_AVG CT_OVER <<<"$CT"

field() { sed -n "s/.*\"$1\":\([^,}]*\).*/\1/p" <<<"$OURS_JSON"; }
echo
echo "== wake-up latency, ${SECONDS_RUN} s at 1 kHz on core ${CORE}, prio ${PRIO} (µs) =="
printf '%-14s %10s %10s %10s %10s %10s %10s %12s\n' "" samples min p50 p99 p99.9 max ">1ms"
printf '%-14s %10s %10s %10s %10s %10s %10s %12s\n' loop_latency "$(field cycles)" "$(field min_us)" \
    "$(field p50_us)" "$(field p99_us)" "$(field p999_us)" "$(field max_us)" "$(field overflow)"
printf '%-14s %10s %10s %10s %10s %10s %10s %12s\n' cyclictest "$CT_N" "$CT_MIN" "$CT_P50" "$CT_P99" \
    "$CT_P999" "$CT_MAX" "$CT_OVER"
echo "loop_latency deadline misses: $(field deadline_misses) (skipped releases $(field skipped_releases))"
echo "{\"tool\":\"cyclictest\",\"samples\":$CT_N,\"min_us\":$CT_MIN,\"p50_us\":$CT_P50,\"p99_us\":$CT_P99,\"p999_us\":$CT_P999,\"max_us\":$CT_MAX,\"avg_us\":$CT_AVG,\"overflow\":$CT_OVER}"
