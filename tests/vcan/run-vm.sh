#!/usr/bin/env bash
# Runs the SocketCAN tests (can-driver/tests/socketcan_vcan.rs, hopper-sim, the vcan benchmark, and the
# whole stack hopping over vcan0: tests/tests/vcan_stack.rs) on vcan0
# inside a qemu guest booted from Debian's kernel, because the host kernel may have no CAN support.
# Prints a pass/fail summary; exits non-zero on a failed or missing test result or a VM timeout.
# Environment (all optional):
#   CARGO_TARGET_DIR       build dir (default <repo>/target); the VM's files go to its vcan-vm/
#   HOPPER_VCAN_CACHE      where the kernel and busybox packages are kept between runs
#                          (default /var/cache/hopper-vcan when writable, else $CARGO_TARGET_DIR/vcan-vm/cache)
#   HOPPER_VCAN_PROFILE    cargo profile of the binaries: dev (default: reuses the test build) or release
#   HOPPER_VCAN_TIMEOUT_S  wall-time limit of the VM in seconds (default 420; a run takes 2–4 min)
set -euo pipefail

REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
TARGET_DIR=${CARGO_TARGET_DIR:-$REPO/target}
WORK=$TARGET_DIR/vcan-vm
if [ -n "${HOPPER_VCAN_CACHE:-}" ]; then
    CACHE=$HOPPER_VCAN_CACHE
elif mkdir -p /var/cache/hopper-vcan 2>/dev/null && [ -w /var/cache/hopper-vcan ]; then
    CACHE=/var/cache/hopper-vcan
else
    CACHE=$WORK/cache
fi
PROFILE=${HOPPER_VCAN_PROFILE:-dev}
TIMEOUT_S=${HOPPER_VCAN_TIMEOUT_S:-420}
case $PROFILE in dev | release) ;; *) echo "HOPPER_VCAN_PROFILE must be dev or release, not '$PROFILE'" >&2; exit 2 ;; esac
case $TIMEOUT_S in '' | *[!0-9]*) echo "HOPPER_VCAN_TIMEOUT_S must be a whole number of seconds, not '$TIMEOUT_S'" >&2; exit 2 ;; esac
APT_UPDATED=0

say() { printf '[vcan] %s\n' "$*" >&2; }
die() { printf '[vcan] ERROR: %s\n' "$*" >&2; exit 1; }

apt_update_once() {
    if [ "$APT_UPDATED" = 0 ]; then
        say "apt-get update"
        apt-get update -qq >"$WORK/apt-update.log" 2>&1 || die "apt-get update failed (see $WORK/apt-update.log)"
        APT_UPDATED=1
    fi
}

# Installs the host tools (qemu, cpio) from Debian's packages when they are missing.
ensure_host_tools() {
    local missing=()
    command -v qemu-system-x86_64 >/dev/null || missing+=(qemu-system-x86)
    command -v cpio >/dev/null || missing+=(cpio)
    [ ${#missing[@]} = 0 ] && return 0
    apt_update_once
    say "apt-get install ${missing[*]}"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" \
        >"$WORK/apt-install.log" 2>&1 || die "apt-get install ${missing[*]} failed (see $WORK/apt-install.log)"
}

# Downloads a Debian package (apt-get download) into $CACHE/download; false when apt cannot get it.
download() { # <package>
    rm -rf "$CACHE/download" && mkdir -p "$CACHE/download"
    (cd "$CACHE/download" && apt-get download -qq "$1") >>"$WORK/apt-download.log" 2>&1
}

# Unpacks the paths of the downloaded package that match the tar patterns into $CACHE/<package>:
# nothing is installed on the host.
unpack() { # <package> <tar wildcard>...
    local dir=$CACHE/$1
    shift
    rm -rf "$dir" && mkdir -p "$dir"
    dpkg-deb --fsys-tarfile "$CACHE"/download/*.deb | tar -x -C "$dir" --wildcards "$@" ||
        die "unpacking $(basename "$dir") failed"
    rm -rf "$CACHE/download"
    touch "$dir/.unpacked"
}

# The versioned kernel package the metapackage linux-image-amd64 points to, e.g. linux-image-6.1.0-48-amd64.
kernel_package() {
    apt-cache depends linux-image-amd64 2>/dev/null |
        sed -n 's/^ *Depends: \(linux-image-[0-9].*-amd64\)$/\1/p' | head -n1
}

# Sets KPKG and KDIR: the kernel image and its CAN modules, from the cache or fetched. With stale apt
# lists (the named kernel gone from the mirror) it updates them once and asks again.
fetch_kernel() {
    KPKG=$(kernel_package)
    if [ -n "$KPKG" ] && [ -f "$CACHE/$KPKG/.unpacked" ]; then
        KDIR=$CACHE/$KPKG
        return 0
    fi
    if [ -z "$KPKG" ] || ! { say "downloading $KPKG" && download "$KPKG"; }; then
        apt_update_once
        KPKG=$(kernel_package)
        [ -n "$KPKG" ] || die "apt-cache depends linux-image-amd64 names no kernel package"
        [ -f "$CACHE/$KPKG/.unpacked" ] || { say "downloading $KPKG" && download "$KPKG"; } ||
            die "apt-get download $KPKG failed (see $WORK/apt-download.log)"
    fi
    KDIR=$CACHE/$KPKG
    if [ ! -f "$KDIR/.unpacked" ]; then
        # Only the kernel image and the CAN modules: the whole package unpacks to ~400 MB.
        unpack "$KPKG" './boot/vmlinuz-*' './lib/modules/*/kernel/net/can/*' './lib/modules/*/kernel/drivers/net/can/*'
        # Kernels of earlier runs are of no more use.
        find "$CACHE" -mindepth 1 -maxdepth 1 -name 'linux-image-*' ! -name "$KPKG" -exec rm -rf {} +
    fi
}

# Sets BBDIR: busybox-static's busybox, from the cache or fetched (not installed: it conflicts with busybox).
fetch_busybox() {
    BBDIR=$CACHE/busybox-static
    [ -f "$BBDIR/.unpacked" ] && return 0
    say "downloading busybox-static"
    download busybox-static || { apt_update_once && download busybox-static; } ||
        die "apt-get download busybox-static failed (see $WORK/apt-download.log)"
    unpack busybox-static ./bin/busybox
}

mkdir -p "$WORK" "$CACHE"
: >"$WORK/apt-download.log"
ensure_host_tools
fetch_kernel
fetch_busybox

# --- build -----------------------------------------------------------------------------------------
# `cargo ... --message-format=json` prints one artifact per line; the executable of target $1 of kind $2.
executable_of() {
    grep -F "\"name\":\"$1\",\"src_path\"" | grep -F "\"kind\":[\"$2\"]" |
        sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -n1
}

cargo_json() { # <log name> <cargo args...>: JSON on stdout, diagnostics in the log
    local log=$WORK/$1.log
    shift
    (cd "$REPO" && cargo "$@" --profile "$PROFILE" --message-format=json 2>"$log") || {
        tail -n 40 "$log" >&2
        die "cargo $* failed (full log: $log)"
    }
}

say "building the tests (cargo test -p can-driver --test socketcan_vcan --no-run --profile $PROFILE)"
TEST_BIN=$(cargo_json build-tests test -p can-driver --test socketcan_vcan --no-run | executable_of socketcan_vcan test)
[ -x "$TEST_BIN" ] || die "no socketcan_vcan test executable in cargo's output"
say "building the benchmark client (cargo build -p can-driver --example vcan_client --profile $PROFILE)"
CLIENT_BIN=$(cargo_json build-client build -p can-driver --example vcan_client | executable_of vcan_client example)
[ -x "$CLIENT_BIN" ] || die "no vcan_client executable in cargo's output"
SIM_BIN=
if grep -q '^name = "hopper-sim"' "$REPO/plant-sim/Cargo.toml" || [ -e "$REPO/plant-sim/src/bin/hopper-sim.rs" ] ||
    [ -e "$REPO/plant-sim/src/bin/hopper-sim/main.rs" ]; then
    say "building hopper-sim (cargo build -p plant-sim --bin hopper-sim --profile $PROFILE)"
    SIM_BIN=$(cargo_json build-sim build -p plant-sim --bin hopper-sim | executable_of hopper-sim bin)
    [ -x "$SIM_BIN" ] || die "no hopper-sim executable in cargo's output"
fi
# The whole stack over vcan0 (tests/tests/vcan_stack.rs): its test binary and the three executables it
# starts (found in the guest through HOPPER_BIN_DIR).
say "building the stack test (cargo test -p stack-tests --test vcan_stack --no-run --profile $PROFILE)"
STACK_TEST_BIN=$(cargo_json build-stack-test test -p stack-tests --test vcan_stack --no-run | executable_of vcan_stack test)
[ -x "$STACK_TEST_BIN" ] || die "no vcan_stack test executable in cargo's output"
say "building hopperd and hopper-planner (cargo build -p daemon -p planner --bins --profile $PROFILE)"
STACK_BINS_JSON=$(cargo_json build-stack build -p daemon -p planner --bins)
HOPPERD_BIN=$(executable_of hopperd bin <<<"$STACK_BINS_JSON")
PLANNER_BIN=$(executable_of hopper-planner bin <<<"$STACK_BINS_JSON")
[ -x "$HOPPERD_BIN" ] || die "no hopperd executable in cargo's output"
[ -x "$PLANNER_BIN" ] || die "no hopper-planner executable in cargo's output"
[ -n "$SIM_BIN" ] || die "the stack test needs hopper-sim, which was not built"
# The result the guest must report for it (next to the socketcan_vcan tests and the benchmark).
STACK_TEST=stack_lockstep_vcan
# ... and the arming rule on the guest's kernel: vcan0 virtual, rcan0 (a vxcan) a real bus.
ARMING_TEST=stack_arming_vxcan
# The host can list the tests without vcan: these names are the results the guest must report.
# Ignored tests (the conformance suite's child-process helper, started by its parent) are left out.
"$TEST_BIN" --list --format terse --ignored 2>/dev/null | sed -n 's/: test$//p' >"$WORK/ignored.list"
"$TEST_BIN" --list --format terse 2>/dev/null | sed -n 's/: test$//p' | grep -vxF -f "$WORK/ignored.list" >"$WORK/tests.list"
[ -s "$WORK/tests.list" ] || die "the socketcan_vcan test executable lists no tests"

# --- initramfs -------------------------------------------------------------------------------------
# The module files to load for vcan and can-raw, dependencies first, from each module's `depends=` field
# (Debian's package ships no modules.dep: depmod runs at install time).
module_load_order() {
    local kmod=$1
    declare -A path_of=() seen=()
    local f base
    while IFS= read -r f; do
        base=${f##*/}
        base=${base%%.ko*}
        path_of[${base//-/_}]=$f
    done < <(cd "$kmod" && find kernel -name '*.ko*')
    visit() {
        local name=${1//-/_} dep deps
        [ -n "${seen[$name]:-}" ] && return 0
        seen[$name]=1
        [ -n "${path_of[$name]:-}" ] || die "kernel module $1 not in $KPKG"
        deps=$(module_field "$kmod/${path_of[$name]}" depends)
        for dep in ${deps//,/ }; do visit "$dep"; done
        printf '%s\n' "${path_of[$name]}"
    }
    visit can_raw
    visit vcan
    # vxcan: a CAN interface that is not vcan, which the launcher must treat as a real bus.
    visit vxcan
}

# Prints a modinfo field of a (possibly compressed) module.
module_field() {
    decompress "$1" | tr '\0' '\n' | sed -n "s/^$2=//p" | head -n1
}

decompress() {
    case $1 in
    *.xz) xz -dc "$1" ;;
    *.zst) zstd -qdc "$1" ;;
    *.gz) gzip -dc "$1" ;;
    *) cat "$1" ;;
    esac
}

# Copies a binary and every shared library ldd names (the dynamic loader too) into the guest root.
copy_with_libs() { # <binary> <guest path>
    install -D -m 0755 "$1" "$ROOT$2"
    strip --strip-all "$ROOT$2" 2>/dev/null || true # smaller image, faster boot
    local lib
    for lib in $(ldd "$1" 2>/dev/null | grep -o '/[^ ]*'); do
        [ -e "$ROOT$lib" ] || install -D -m 0755 "$(readlink -f "$lib")" "$ROOT$lib"
    done
}

build_initramfs() {
    local kmod m name order
    kmod=$(echo "$KDIR"/lib/modules/*)
    [ -d "$kmod/kernel" ] || die "no modules in $KPKG"
    order=$(module_load_order "$kmod") || exit 1 # it said why
    ROOT=$WORK/root && rm -rf "$ROOT" && mkdir -p "$ROOT"/{bin,sbin,proc,sys,dev,tmp,hopper/bin,hopper/modules}
    install -m 0755 "$BBDIR/bin/busybox" "$ROOT/bin/busybox"
    for name in $("$BBDIR/bin/busybox" --list); do
        [ -e "$ROOT/bin/$name" ] || ln -s busybox "$ROOT/bin/$name"
    done
    : >"$ROOT/hopper/modules.list"
    for m in $order; do
        name=${m##*/}
        name=${name%%.ko*}.ko
        decompress "$kmod/$m" >"$ROOT/hopper/modules/$name"
        echo "$name" >>"$ROOT/hopper/modules.list"
    done
    install -m 0755 "$REPO/tests/vcan/guest-init.sh" "$ROOT/init"
    cp "$WORK/tests.list" "$ROOT/hopper/tests.list"
    copy_with_libs "$TEST_BIN" /hopper/bin/socketcan_vcan
    copy_with_libs "$CLIENT_BIN" /hopper/bin/vcan_client
    [ -z "$SIM_BIN" ] || copy_with_libs "$SIM_BIN" /hopper/bin/hopper-sim
    copy_with_libs "$STACK_TEST_BIN" /hopper/bin/vcan_stack
    copy_with_libs "$HOPPERD_BIN" /hopper/bin/hopperd
    copy_with_libs "$PLANNER_BIN" /hopper/bin/hopper-planner
    # Uncompressed: decompressing inside an emulated CPU would cost more than the larger image.
    (cd "$ROOT" && find . | cpio -o -H newc --quiet) >"$WORK/initrd.cpio" || die "cpio failed"
}

say "building the initramfs ($KPKG modules, busybox, test binaries)"
build_initramfs

# Sets KERNEL, what qemu boots. The bzImage's xz decompression costs the emulated CPU ~10 s, so the
# ELF vmlinux inside it is unpacked here once and booted through its PVH entry note; vmlinuz when
# that cannot be done (another compression, no PVH note, no readelf).
choose_kernel() {
    local vmlinuz out=$KDIR/vmlinux off
    vmlinuz=$(echo "$KDIR"/boot/vmlinuz-*)
    if [ ! -f "$out.checked" ]; then
        rm -f "$out"
        off=$(LC_ALL=C grep -a -b -o -m1 $'\xfd7zXZ\x00' "$vmlinuz" | head -n1 | cut -d: -f1 || true)
        # xz stops at the end of its stream and tail may die of SIGPIPE: not an error (pipefail).
        # Note type 0x12 is XEN_ELFNOTE_PHYS32_ENTRY, the PVH entry point qemu needs.
        if [ -n "$off" ] && { tail -c +$((off + 1)) "$vmlinuz" || true; } | xz -dc --single-stream >"$out" 2>/dev/null &&
            readelf -n "$out" 2>/dev/null | grep -c '(0x00000012)' >/dev/null; then
            :
        else
            rm -f "$out"
        fi
        touch "$out.checked"
    fi
    if [ -f "$out" ]; then KERNEL=$out; else KERNEL=$vmlinuz; fi
}

# --- boot ------------------------------------------------------------------------------------------
choose_kernel
LOG=$WORK/console.log
say "booting the VM (qemu TCG, software emulation; timeout ${TIMEOUT_S} s)"
VM_START=$(date +%s)
set +e
timeout --kill-after=10 "$TIMEOUT_S" qemu-system-x86_64 -accel tcg -cpu max -smp 1 -m 512 -nographic \
    -no-reboot -kernel "$KERNEL" -initrd "$WORK/initrd.cpio" \
    -append "console=ttyS0 quiet panic=-1" </dev/null 2>"$WORK/qemu.stderr" | tr -d '\r' | sed 's/^.*\(HOPPER-VCAN-[A-Z]*\)/\1/' >"$LOG"
VM_RC=${PIPESTATUS[0]}
set -e
VM_S=$(($(date +%s) - VM_START))

# --- report ----------------------------------------------------------------------------------------
show_output_of() { # prints the console output of test $1
    awk -v t="$1" '$0 == "HOPPER-VCAN-BEGIN " t {on=1; next} on && index($0, "HOPPER-VCAN-RESULT " t " ") == 1 {exit} on' "$LOG"
}

FAILED=0
GUEST_S=$(sed -n 's/^HOPPER-VCAN-DONE uptime_s=//p' "$LOG" | head -n1)
echo "vcan tests in qemu (software emulation, $KPKG, $PROFILE build): VM ${VM_S} s wall, guest up ${GUEST_S:-?} s"
if [ "$VM_RC" = 124 ] || [ "$VM_RC" = 137 ]; then
    echo "  VM TIMEOUT after ${TIMEOUT_S} s"
    FAILED=1
elif [ "$VM_RC" != 0 ]; then
    echo "  qemu exited with status $VM_RC: $(tail -n 3 "$WORK/qemu.stderr")"
    FAILED=1
fi
if ! grep -qx 'HOPPER-VCAN-SETUP OK' "$LOG"; then
    echo "  guest setup failed: $(grep -m1 '^HOPPER-VCAN-SETUP' "$LOG" || echo 'no setup report')"
    FAILED=1
fi
EXPECTED=$(cat "$WORK/tests.list")
EXPECTED+=$'\n'vcan_benchmark
EXPECTED+=$'\n'$STACK_TEST
EXPECTED+=$'\n'stack_busoff_vcan
EXPECTED+=$'\n'$ARMING_TEST
while IFS= read -r t; do
    [ -n "$t" ] || continue
    result=$(grep -F "HOPPER-VCAN-RESULT $t " "$LOG" | head -n1 || true)
    verdict=$(echo "$result" | awk '{ print $3 }')
    secs=$(echo "$result" | sed -n 's/.* t_s=\([0-9.]*\).*/\1/p')
    case $verdict in
    PASS) printf '  PASS     %6s s  %s\n' "$secs" "$t" ;;
    FAIL)
        printf '  FAIL     %6s s  %s\n' "$secs" "$t"
        show_output_of "$t" | tail -n 30 | sed 's/^/           | /'
        FAILED=1
        ;;
    *)
        printf '  MISSING  %s (no result reported)\n' "$t"
        FAILED=1
        ;;
    esac
done <<<"$EXPECTED"
if grep -q '^HOPPER-VCAN-BENCH ' "$LOG"; then
    echo "vcan0 benchmark ($PROFILE build in qemu TCG software emulation: not the speed of real hardware):"
    sed -n 's/^HOPPER-VCAN-BENCH /  /p' "$LOG"
fi
if ! grep -q '^HOPPER-VCAN-DONE' "$LOG"; then
    echo "  the guest did not finish; last console lines:"
    tail -n 20 "$LOG" | sed 's/^/           | /'
    FAILED=1
fi
if [ "$FAILED" != 0 ]; then
    echo "vcan: FAILED (console log: $LOG)"
    exit 1
fi
echo "vcan: all $(grep -c . <<<"$EXPECTED") passed"
