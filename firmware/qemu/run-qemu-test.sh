#!/bin/sh
# Boot Debian's armmp kernel under qemu-system-arm -M virt with a busybox initrd and a PLazeR DT node,
# then insmod plazer.ko and run the in-VM tests (init, plazer_test.c).  Prints the VM's console and ends
# with the VM's own "PLAZER-QEMU-TEST: PASS|FAIL" line; exit status 0 only on PASS.
# Needs: scripts/setup-toolchain.sh done, and `make module-armmp` (the Makefile's qemu-test target does it).
set -eu
HERE=$(cd "$(dirname "$0")" && pwd)
FW=$(dirname "$HERE")
TOOLCHAIN=${PLAZER_TOOLCHAIN:-/opt/plazer-toolchain}
# shellcheck disable=SC1091
. "$TOOLCHAIN/.complete-v5"
B="$FW/build/qemu"
KO="$FW/build/mod-armmp/linux/plazer.ko"
[ -f "$KO" ] || { echo "run-qemu-test: $KO missing (make module-armmp)" >&2; exit 2; }
rm -rf "$B"
mkdir -p "$B/root/bin" "$B/root/dev" "$B/root/proc" "$B/root/sys" "$B/root/tmp"

arm-linux-gnueabihf-gcc -std=c99 -D_GNU_SOURCE -O2 -static -Wall -Wextra -Werror \
    -I"$FW/include" -I"$FW/include/uapi" "$HERE/plazer_test.c" "$FW/core/libplazer.c" -lm -pthread \
    -o "$B/root/plazer_test"
make -s -C "$FW" build/plazer-capture.armhf
cp "$FW/build/plazer-capture.armhf" "$B/root/bin/plazer-capture"
cp "$BUSYBOX_ARMHF" "$B/root/bin/busybox"
cp "$HERE/init" "$B/root/init"
cp "$FW/include/plazer_regs.sh" "$B/root/plazer_regs.sh"
chmod +x "$B/root/init"
cp "$KO" "$B/root/plazer.ko"
(cd "$B/root" && find . | cpio -o -H newc --quiet) | gzip -1 > "$B/initrd.gz"

# no NIC: the default one needs a PXE ROM package and the test has no use for it
MACHINE="-M virt -cpu cortex-a15 -m 256 -smp 1 -nic none"
# shellcheck disable=SC2086
qemu-system-arm $MACHINE -machine dumpdtb="$B/virt.dtb" -nographic >/dev/null 2>&1
dtc -q -I dtb -O dts -o "$B/virt.dts" "$B/virt.dtb"
cat "$B/virt.dts" "$FW/dt/plazer-qemu-virt.dtsi" > "$B/plazer.dts"
dtc -q -I dts -O dtb -o "$B/plazer.dtb" "$B/plazer.dts"

# shellcheck disable=SC2086
timeout 600 qemu-system-arm $MACHINE -nographic -no-reboot -kernel "$ARMMP_VMLINUZ" \
    -initrd "$B/initrd.gz" -dtb "$B/plazer.dtb" \
    -append "console=ttyAMA0 mem=240M panic=-1 rdinit=/init" </dev/null | tee "$B/console.log"
grep -q "^PLAZER-QEMU-TEST: PASS" "$B/console.log"
