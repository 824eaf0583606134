#!/usr/bin/env bash
# Does serving Foxglove cost hopperd deadlines? Pairs of real-time `hopper run`s, one left alone
# and one watched: `hopper foxglove` serving its channels and a client (the foxglove_watch
# example, which subscribes to every channel as the Foxglove app does) connected through the
# whole run. Prints each run's deadline misses, wake-up latency p50/p99/max, AE and, for the
# watched runs, the state samples the client received; then the totals of both kinds.
#
#   tools/scripts/foxglove-rt.sh [PAIRS (3)] [HOPS (15)] [PORT (8765)]
#
# The alone and watched runs alternate, so a stall of this shared VM hits either kind. Needs
# root for SCHED_FIFO (hopperd says which rights it lacks otherwise). FOXGLOVE_CPUS=0 runs the
# server and the client on CPU 0 only (taskset), away from hopperd's core 1, as on the robot
# where the RT core is isolated (isolcpus) and nothing else runs there.
set -euo pipefail

PAIRS="${1:-3}"
HOPS="${2:-15}"
PORT="${3:-8765}"
case "$PAIRS$HOPS$PORT" in *[!0-9]*) echo "foxglove-rt: arguments must be integers" >&2; exit 2 ;; esac
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}/release"
(cd "$ROOT" && cargo build --release -q -p tools --bin hopper --example foxglove_watch \
    -p plant-sim -p daemon -p planner --bins)
OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT
SERVER=""
PIN=()
if [[ -n ${FOXGLOVE_CPUS:-} ]]; then PIN=(taskset -c "$FOXGLOVE_CPUS"); fi

# fail WHAT FILE...: says what failed with the files' tails, stops a server this run started.
fail() {
    local what="$1"
    shift
    [[ -n $SERVER ]] && kill "$SERVER" 2>/dev/null
    echo "foxglove-rt: $what:" >&2
    tail -n 20 "$@" >&2
    exit 1
}

field() { grep -o "\"$2\":[^,}]*" "$1" | tail -1 | cut -d: -f2; }

# one_run TAG WATCHED(0|1): prints "misses p50_us p99_us max_us ae_pct states_received"
one_run() {
    local tag="$1" watched="$2" states="-" client=""
    export HOPPER_IPC_PREFIX="foxglovert-$$-$tag"
    if [[ $watched == 1 ]]; then
        "${PIN[@]}" "$TARGET/hopper" foxglove --host 127.0.0.1 --port "$PORT" 2>"$OUT/$tag.server" &
        SERVER=$!
        "${PIN[@]}" "$TARGET/examples/foxglove_watch" "$PORT" >"$OUT/$tag.client" 2>"$OUT/$tag.client.err" &
        client=$!
        # Connected and subscribed before the stack starts.
        for _ in $(seq 100); do
            grep -q subscribed "$OUT/$tag.client.err" 2>/dev/null && break
            sleep 0.1
        done
        grep -q subscribed "$OUT/$tag.client.err" ||
            fail "the client did not connect" "$OUT/$tag.server" "$OUT/$tag.client.err"
    fi
    "$TARGET/hopper" run --no-build --realtime --bus "shm:foxglovert-$$-$tag" --hops "$HOPS" --json \
        >"$OUT/$tag.json" 2>"$OUT/$tag.err" || fail "hopper run failed" "$OUT/$tag.err"
    if [[ $watched == 1 ]]; then
        kill -TERM "$SERVER"
        wait "$SERVER" || { SERVER=""; fail "hopper foxglove failed" "$OUT/$tag.server"; }
        SERVER=""
        wait "$client" || true
        states="$(grep -o '"hopper/state":{[^}]*}' "$OUT/$tag.client" | grep -o '"messages":[0-9]*' | cut -d: -f2)"
    fi
    echo "$(field "$OUT/$tag.json" deadline_misses) $(field "$OUT/$tag.json" wakeup_p50_us)" \
         "$(field "$OUT/$tag.json" wakeup_p99_us) $(field "$OUT/$tag.json" wakeup_max_us)" \
         "$(field "$OUT/$tag.json" ae_pct) ${states:-0}"
}

printf '%-5s %-8s %7s %8s %8s %9s %9s %14s\n' pair kind misses p50_us p99_us max_us ae_pct client_states
declare -A misses=([alone]=0 [watched]=0)
for ((i = 1; i <= PAIRS; i++)); do
    for kind in alone watched; do
        read -r m p50 p99 max ae states < <(one_run "$kind$i" "$([[ $kind == watched ]] && echo 1 || echo 0)")
        printf '%-5s %-8s %7s %8.1f %8.1f %9.1f %9.4f %14s\n' "$i" "$kind" "$m" "$p50" "$p99" "$max" "$ae" "$states"
        misses[$kind]=$((misses[$kind] + m))
    done
done
echo "deadline misses over $PAIRS runs of $HOPS hops each: alone ${misses[alone]}, watched by Foxglove ${misses[watched]}${FOXGLOVE_CPUS:+ (server and client on CPUs $FOXGLOVE_CPUS)}"
