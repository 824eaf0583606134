#!/usr/bin/env bash
# hopperd's real-time cycle compute (wake-up to end of work) with the fourth- and the fifth-order
# EFL, in alternating runs on the same machine: hopperd (core 1, SCHED_FIFO 80, --efl-order 4|5)
# started first, then hopper-planner and hopper-sim --realtime (robot.toml, the study's start
# apex) on core 0. Prints per run hopperd's --stats-json compute and wake-up figures and what it
# did (plans applied, faults: a VM stall can throw the observer past its bound).
#
#   daemon/scripts/compute-efl-order.sh [SECONDS (20)] [PAIRS (3)]
#
# Needs the release binaries (cargo build --release -p daemon -p planner -p plant-sim --bins) and
# root or CAP_SYS_NICE + CAP_IPC_LOCK. (hopperd is started before the simulator so that its
# observer starts on the robot at its apex; started after, it reads a robot already falling.)
set -euo pipefail
S="${1:-20}"
PAIRS="${2:-3}"
case "$S$PAIRS" in *[!0-9]*) echo "compute-efl-order: arguments must be integers" >&2; exit 2 ;; esac
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
BIN="${CARGO_TARGET_DIR:-$ROOT/target}/release"
for b in hopperd hopper-planner hopper-sim; do
    [[ -x $BIN/$b ]] || { echo "compute-efl-order: no $BIN/$b (build it first)" >&2; exit 2; }
done
CFG="$(mktemp -d)"
trap 'rm -rf "$CFG"' EXIT
# Staleness limits raised so that a VM stall of the simulator does not end the hopping (this
# measures the loop), the simulated drive's watchdog at 0.5 s.
sed -e "s/^stale_encoder_cycles = .*/stale_encoder_cycles = 1000/" \
    -e "s/^stale_heartbeat_periods = .*/stale_heartbeat_periods = 100/" \
    "$ROOT/config/hopperd.toml" >"$CFG/hopperd.toml"
cp "$ROOT/config/hopper-c.toml" "$CFG/"
sed -e "s/watchdog_s = 0.05/watchdog_s = 0.5/" "$ROOT/config/can.toml" >"$CFG/can.toml"
export IOX2_LOG_LEVEL=Error
for p in $(seq "$PAIRS"); do
    for o in 4 5; do
        name="efl$$p${p}o$o"
        export HOPPER_IPC_PREFIX="$name"
        "$BIN/hopperd" --config "$CFG/hopperd.toml" --bus "shm:$name" --arm --stats-json \
            --efl-order "$o" --max-cycles $((S * 1000)) --schedule "$ROOT/config/study-apex.toml" \
            >"$CFG/d.out" 2>"$CFG/d.err" &
        D=$!
        sleep 0.3
        taskset -c 0 "$BIN/hopper-planner" --config "$CFG/hopperd.toml" >/dev/null 2>&1 &
        PL=$!
        sleep 0.3
        taskset -c 0 "$BIN/hopper-sim" --bus "shm:$name" --realtime --rt-priority 70 --seed 1 \
            --start-apex-m 0.634 2>/dev/null &
        SIM=$!
        wait "$D" || true
        kill "$SIM" "$PL" 2>/dev/null || true
        wait "$SIM" "$PL" 2>/dev/null || true
        grep FAULT "$CFG/d.err" | head -n 1 || true
        python3 - "$CFG/d.out" "$o" "$p" <<'PY'
import json, sys
d = json.loads(open(sys.argv[1]).read().splitlines()[-1])
keys = ["cycles", "compute_p50_us", "compute_p99_us", "compute_p999_us", "compute_max_us",
        "wakeup_p99_us", "deadline_misses", "plans_applied", "plan_fallbacks", "faults"]
print(f"efl order {sys.argv[2]} run {sys.argv[3]}: " + ", ".join(f"{k} {d.get(k)}" for k in keys))
PY
    done
done
