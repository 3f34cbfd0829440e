#!/bin/sh
# Install everything the firmware checks need on Debian 12 (bookworm), idempotently.
#
# Native packages come from apt-get.  The armhf pieces (armmp kernel headers, kernel image, busybox) are
# fetched with `apt-get download` and unpacked with `dpkg-deb -x` into a private prefix, because installing
# any :armhf package with apt would replace the native gcc/g++ toolchain (see shared/notes/toolchain.md).
#
# Usage: setup-toolchain.sh            (as root; prints the prefix it prepared)
#        PLAZER_TOOLCHAIN=/some/dir setup-toolchain.sh
# A second run finds the stamp file and returns in well under a second.
set -eu

PREFIX=${PLAZER_TOOLCHAIN:-/opt/plazer-toolchain}
STAMP="$PREFIX/.complete-v5"

APT_PACKAGES="build-essential bc kmod cpio device-tree-compiler gcc-arm-linux-gnueabihf libc6-dev-armhf-cross
qemu-user-static qemu-system-arm busybox-static sparse cppcheck clang-tidy linux-headers-amd64 xz-utils
python3-venv"

have_all_native() {
    for p in $APT_PACKAGES; do
        dpkg-query -W -f='${Status}\n' "$p" 2>/dev/null | grep -q '^install ok installed$' || return 1
    done
}

if [ -f "$STAMP" ] && have_all_native; then
    cat "$STAMP"
    exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
    echo "setup-toolchain: must run as root (apt-get install)" >&2
    exit 1
fi

export DEBIAN_FRONTEND=noninteractive
if ! dpkg --print-foreign-architectures | grep -qx armhf; then
    dpkg --add-architecture armhf
    NEED_UPDATE=1
fi
if [ -n "${NEED_UPDATE:-}" ] || [ ! -d /var/lib/apt/lists ] || \
   ! ls /var/lib/apt/lists/*binary-armhf_Packages* >/dev/null 2>&1; then
    apt-get update -q
fi
if ! have_all_native; then
    # shellcheck disable=SC2086
    apt-get install -y -q --no-install-recommends $APT_PACKAGES
fi

# The kernel ABI that linux-headers-amd64 pulls in (e.g. 6.1.0-58); the armmp pieces must be the same build.
ABI=$(dpkg-query -W -f='${Depends}' linux-headers-amd64 | sed -n 's/.*linux-headers-\([0-9.]*-[0-9]*\)-amd64.*/\1/p')
KVER=$(echo "$ABI" | sed 's/^\([0-9]*\.[0-9]*\).*/\1/')
[ -n "$ABI" ] || { echo "setup-toolchain: cannot tell the kernel ABI" >&2; exit 1; }

mkdir -p "$PREFIX/debs" "$PREFIX/root"
cd "$PREFIX/debs"
for pkg in "linux-headers-$ABI-armmp:armhf" "linux-image-$ABI-armmp:armhf" "busybox-static:armhf" \
           "linux-kbuild-$KVER:armhf"; do
    name=${pkg%%:*}
    # (the sandbox user _apt may not write into $PREFIX; downloading as root is what we want here)
    ls "${name}"_*_armhf.deb >/dev/null 2>&1 || apt-get download -q -o APT::Sandbox::User=root "$pkg"
done
for deb in ./*.deb; do
    marker="$PREFIX/root/.x-$(basename "$deb")"
    [ -f "$marker" ] || { dpkg-deb -x "$deb" "$PREFIX/root"; touch "$marker"; }
done

# The armmp headers' scripts/ and tools/ point at linux-kbuild-$KVER, the host programs.  Most of them
# (fixdep, genksyms, recordmcount) are arch-neutral, so the native amd64 ones serve; modpost is not: it has
# the target's struct sizes compiled in (device-table aliases).  So scripts/ is a copy of the native kbuild
# with mod/modpost replaced by a wrapper that runs the armhf modpost under qemu-arm-static (binfmt_misc is
# not needed and may be unavailable in containers).
KB="$PREFIX/kbuild-cross"
# (Debian's modpost is itself a chooser that execs modpost.real-<endian>-<bits>; armmp is lsb-32.)
if [ ! -x "$KB/scripts/mod/modpost.armhf" ]; then
    rm -rf "$KB"
    mkdir -p "$KB"
    cp -a "/usr/lib/linux-kbuild-$KVER/scripts" "$KB/scripts"
    cp "$PREFIX/root/usr/lib/linux-kbuild-$KVER/scripts/mod/modpost.real-lsb-32" "$KB/scripts/mod/modpost.armhf"
    cat > "$KB/scripts/mod/modpost" <<WRAP
#!/bin/sh
exec /usr/bin/qemu-arm-static -L /usr/arm-linux-gnueabihf "$KB/scripts/mod/modpost.armhf" "\$@"
WRAP
    chmod +x "$KB/scripts/mod/modpost"
fi
HDR="$PREFIX/root/usr/src/linux-headers-$ABI-armmp"
[ -d "$HDR" ] || { echo "setup-toolchain: $HDR missing after unpacking" >&2; exit 1; }
ln -sfn "$KB/scripts" "$HDR/scripts"
ln -sfn "/usr/lib/linux-kbuild-$KVER/tools" "$HDR/tools"

# checkpatch.pl and the DE1-SoC device tree (to compile the PLazeR node into the real board DT): from the
# source tarball, of which only these few files are kept.
CP="$PREFIX/checkpatch"
if [ ! -x "$CP/scripts/checkpatch.pl" ] || [ ! -f "$CP/arch/arm/boot/dts/socfpga_cyclone5_de1soc.dts" ]; then
    ls linux-source-"$KVER"_*.deb >/dev/null 2>&1 || apt-get download -q -o APT::Sandbox::User=root "linux-source-$KVER"
    mkdir -p "$CP/src"
    dpkg-deb --fsys-tarfile linux-source-"$KVER"_*.deb | tar -x -C "$CP/src" --wildcards '*.tar.xz'
    tar -xJf "$CP"/src/usr/src/linux-source-"$KVER".tar.xz -C "$CP" --strip-components=1 \
        "linux-source-$KVER/scripts/checkpatch.pl" "linux-source-$KVER/scripts/spelling.txt" \
        "linux-source-$KVER/scripts/const_structs.checkpatch" \
        --wildcards "linux-source-$KVER/arch/arm/boot/dts/socfpga*" "linux-source-$KVER/include/dt-bindings"
    rm -rf "$CP/src" linux-source-"$KVER"_*.deb
fi

# dt-schema (PyPI dtschema) in a private venv of Debian's python3, to validate the DT binding and its example.
DTS="$PREFIX/dtschema"
if [ ! -x "$DTS/bin/dt-validate" ]; then
    rm -rf "$DTS"
    /usr/bin/python3 -m venv "$DTS"
    "$DTS/bin/pip" install -q --disable-pip-version-check "dtschema==2026.9"
fi

{
    echo "PLAZER_TOOLCHAIN=$PREFIX"
    echo "KERNEL_ABI=$ABI"
    echo "KDIR_AMD64=/usr/src/linux-headers-$ABI-amd64"
    echo "KDIR_ARMMP=$HDR"
    echo "ARMMP_VMLINUZ=$PREFIX/root/boot/vmlinuz-$ABI-armmp"
    echo "ARMMP_MODULES=$PREFIX/root/lib/modules/$ABI-armmp"
    echo "BUSYBOX_ARMHF=$PREFIX/root/bin/busybox"
    echo "CHECKPATCH=$CP/scripts/checkpatch.pl"
    echo "KERNEL_DTS=$CP/arch/arm/boot/dts"
    echo "KERNEL_DT_INCLUDE=$CP/include"
    echo "DTSCHEMA=$DTS/bin"
} > "$STAMP.tmp"
mv "$STAMP.tmp" "$STAMP"
cat "$STAMP"
