#!/bin/sh
# /init of the qemu guest built by tests/vcan/run-vm.sh. Loads the CAN modules, brings vcan0 up, runs
# every test listed in /hopper/tests.list, the vcan benchmark and the stack tests (stack_lockstep_vcan:
# the three hopper processes hopping over vcan0; stack_busoff_vcan: a bus-off faults them), and reports
# over the serial console:
#   HOPPER-VCAN-SETUP OK | FAIL <why>
#   HOPPER-VCAN-BEGIN <test> ... (its output) ... HOPPER-VCAN-RESULT <test> PASS|FAIL rc=<code> t_s=<secs>
#   HOPPER-VCAN-BENCH <key>=<value> ...
#   HOPPER-VCAN-DONE
# then powers the VM off. A test that runs past HOPPER_TEST_TIMEOUT_S seconds (the stack test:
# HOPPER_STACK_TIMEOUT_S) is killed and fails.
export PATH=/bin:/sbin
export HOPPER_REQUIRE_VCAN=1
export HOPPER_SIM_BIN=/hopper/bin/hopper-sim
# The stack test (vcan_stack) finds hopper-sim, hopperd and hopper-planner here.
export HOPPER_BIN_DIR=/hopper/bin
HOPPER_TEST_TIMEOUT_S=120
# The stack test hops in emulated time: it gets longer.
HOPPER_STACK_TIMEOUT_S=240

mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
mount -t tmpfs tmp /tmp
# iceoryx2 (hopper's IPC and the stack test) keeps its shared memory in /dev/shm.
mkdir -p /dev/shm
mount -t tmpfs shm /dev/shm
ip link set lo up

finish() {
    echo "HOPPER-VCAN-DONE uptime_s=$(uptime_s)"
    poweroff -f
}

setup() {
    for m in $(cat /hopper/modules.list); do
        insmod "/hopper/modules/$m" || { echo "HOPPER-VCAN-SETUP FAIL insmod $m"; return 1; }
    done
    ip link add dev vcan0 type vcan || { echo "HOPPER-VCAN-SETUP FAIL ip link add vcan0"; return 1; }
    ip link set vcan0 up || { echo "HOPPER-VCAN-SETUP FAIL ip link set vcan0 up"; return 1; }
    # A CAN interface of another kind, named like neither (the kernel names its peer vxcan0): the
    # arming test's real bus.
    ip link add dev rcan0 type vxcan || { echo "HOPPER-VCAN-SETUP FAIL ip link add rcan0"; return 1; }
    ip link set rcan0 up || { echo "HOPPER-VCAN-SETUP FAIL ip link set rcan0 up"; return 1; }
    echo "HOPPER-VCAN-SETUP OK"
}

# Seconds since boot, to 10 ms (guest clock).
uptime_s() { read -r up _ </proc/uptime && echo "$up"; }

run_one() { # <name> <timeout s> <command...>
    name=$1
    limit=$2
    shift 2
    echo "HOPPER-VCAN-BEGIN $name"
    t0=$(uptime_s)
    timeout "$limit" "$@" 2>&1
    rc=$?
    t1=$(uptime_s)
    if [ "$rc" = 0 ]; then verdict=PASS; else verdict=FAIL; fi
    echo "HOPPER-VCAN-RESULT $name $verdict rc=$rc t_s=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }')"
}

setup || finish
cd /tmp
while read -r t; do
    [ -n "$t" ] && run_one "$t" "$HOPPER_TEST_TIMEOUT_S" /hopper/bin/socketcan_vcan --exact "$t" --test-threads=1 --nocapture
done </hopper/tests.list
if [ -x /hopper/bin/vcan_client ]; then
    run_one vcan_benchmark "$HOPPER_TEST_TIMEOUT_S" /hopper/bin/vcan_client bench --iface vcan0
fi
# hopper-sim + hopper-planner + hopperd lock-step over vcan0: it must hop.
run_one stack_lockstep_vcan "$HOPPER_STACK_TIMEOUT_S" /hopper/bin/vcan_stack --exact lockstep_stack_hops_over_vcan0 --test-threads=1 --nocapture
# ... and a bus-off error frame on vcan0 faults it (issue 15).
run_one stack_busoff_vcan "$HOPPER_STACK_TIMEOUT_S" /hopper/bin/vcan_stack --exact a_bus_off_on_vcan0_faults_the_hopping_stack --test-threads=1 --nocapture
# The kernel says vcan0 is virtual and rcan0 (a vxcan) is not: the launcher refuses the simulator there.
run_one stack_arming_vxcan "$HOPPER_TEST_TIMEOUT_S" /hopper/bin/vcan_stack --exact a_non_vcan_interface_gets_no_simulator_and_no_arming --test-threads=1 --nocapture
finish
