#!/usr/bin/env bash
# VCAN_VM_TIMEOUT (default 2400 s) bounds the VM: a TCG-emulated VM on a busy 2-vCPU host took over 900 s.
# Run a command where a real Linux kernel's vcan0 exists, on a machine whose kernel has no CAN:
# boot Debian's kernel under QEMU (software emulation), the host's root shared over 9p (same
# paths, same Python environment), load can, can-raw, can-dev and vcan, bring up vcan0, run the
# command in the current directory, power off; exit with the command's status.
# (shared/reference/vcan-in-a-vm.md describes the method.)
#
#   scripts/vcan-vm.sh [--txqueuelen N] [--memory MB] -- COMMAND [ARGS...]
#
# Installs what it needs from Debian's packages when missing (qemu-system-x86, busybox-static,
# cpio, can-utils; the kernel package is downloaded and unpacked, not installed), caching the
# kernel and the initramfs in $VCAN_VM_DIR (default .vcan-vm/ in the repository).
set -euo pipefail
txqueuelen=1000
memory=2048
while [ "$#" -gt 0 ]; do
    case "$1" in
        --txqueuelen) txqueuelen="$2"; shift 2 ;;
        --memory) memory="$2"; shift 2 ;;
        --) shift; break ;;
        *) echo "vcan-vm: unknown option $1 (usage: vcan-vm.sh [--txqueuelen N] -- CMD...)" >&2; exit 2 ;;
    esac
done
[ "$#" -gt 0 ] || { echo "vcan-vm: no command given" >&2; exit 2; }
work="${VCAN_VM_DIR:-$(cd "$(dirname "$0")/.." && pwd)/.vcan-vm}"
mkdir -p "$work"

need=()
for tool in qemu-system-x86_64:qemu-system-x86 busybox:busybox-static cpio:cpio candump:can-utils; do
    command -v "${tool%%:*}" >/dev/null || need+=("${tool##*:}")
done
if [ "${#need[@]}" -gt 0 ]; then
    echo "vcan-vm: installing ${need[*]} from Debian's packages" >&2
    install() { DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${need[@]}" >&2; }
    install || { apt-get update -q >&2 && install; }
fi

if [ ! -f "$work/vmlinuz" ]; then
    package=$(apt-cache search --names-only '^linux-image-6\.1\.0-[0-9]+-amd64$' \
        | sed 's/ .*//' | sort -V | tail -1)
    [ -n "$package" ] || { echo "vcan-vm: no linux-image-6.1.0-*-amd64 package found" >&2; exit 1; }
    echo "vcan-vm: unpacking $package" >&2
    rm -rf "$work/kernel" && mkdir -p "$work/kernel"
    (cd "$work" && apt-get download -q "$package" >&2 && dpkg -x "$package"_*.deb kernel && rm -f "$package"_*.deb)
    cp "$work"/kernel/boot/vmlinuz-* "$work/vmlinuz"
    rm -f "$work/initrd.gz"  # its modules belong to the kernel it was built for
fi
modules=$(echo "$work"/kernel/lib/modules/*)
module() { find "$modules" -name "$1.ko" | head -1; }

if [ ! -f "$work/initrd.gz" ]; then
    root="$work/initramfs"
    rm -rf "$root" && mkdir -p "$root"/{bin,dev,proc,sys,newroot,modules}
    cp "$(command -v busybox)" "$root/bin/busybox"
    for m in virtio_ring virtio virtio_pci_legacy_dev virtio_pci_modern_dev virtio_pci \
             9pnet 9pnet_virtio netfs fscache 9p; do
        cp "$(module "$m")" "$root/modules/"
    done
    cat > "$root/init" <<'INIT'
#!/bin/busybox sh
/bin/busybox --install -s /bin
mount -t proc proc /proc; mount -t sysfs sys /sys; mount -t devtmpfs dev /dev
for m in virtio_ring virtio virtio_pci_legacy_dev virtio_pci_modern_dev virtio_pci 9pnet \
         9pnet_virtio netfs fscache 9p; do insmod /modules/$m.ko; done
mount -t 9p -o trans=virtio,version=9p2000.L,msize=512000 hostroot /newroot
inner=$(sed -n 's/.*vcanvm.inner=\([^ ]*\).*/\1/p' /proc/cmdline)
exec switch_root /newroot /bin/sh "$inner"
INIT
    chmod +x "$root/init"
    (cd "$root" && find . | cpio -o -H newc --quiet | gzip -1 > "$work/initrd.gz")
fi

# The script the VM runs inside the host's root: mounts, CAN modules, vcan0, the command.
inner="$work/inner-$$.sh"
status="$work/status-$$"
rm -f "$status"
{
    echo '#!/bin/sh'
    printf 'export PATH=%q HOME=%q LANG=C.UTF-8 MPLBACKEND=Agg\n' "$PATH" "${HOME:-/root}"
    echo 'mount -t proc proc /proc; mount -t sysfs sys /sys; mount -t devtmpfs dev /dev'
    echo 'mkdir -p /dev/shm /dev/pts; mount -t tmpfs shm /dev/shm; mount -t devpts devpts /dev/pts'
    # temporary files on the VM's own tmpfs: files opened and then unlinked (pytest's capture,
    # tempfile) break over 9p; /tmp itself stays the host's (the checkout may live there)
    echo 'mkdir -p /dev/shm/tmp; export TMPDIR=/dev/shm/tmp'
    # sch_tbf: a token-bucket qdisc lets a test make vcan as slow as a real bus (ENOBUFS)
    for m in can can-raw can-dev vcan sch_tbf; do echo "$(command -v busybox) insmod $(module "$m")"; done
    echo 'ip link set lo up'
    for i in 0 1 2; do echo "ip link add dev vcan$i type vcan && ip link set vcan$i txqueuelen $txqueuelen up"; done
    printf 'cd %q\n' "$PWD"
    printf '%q ' "$@"; echo
    echo "echo \$? > $status"
    echo 'sync; echo o > /proc/sysrq-trigger; sleep 10'
} > "$inner"
chmod +x "$inner"

rc=0
timeout "${VCAN_VM_TIMEOUT:-2400}" qemu-system-x86_64 -accel tcg -cpu max -m "$memory" -smp 2 -nographic -no-reboot \
    -kernel "$work/vmlinuz" -initrd "$work/initrd.gz" \
    -append "console=ttyS0 panic=-1 quiet loglevel=1 vcanvm.inner=$inner" \
    -virtfs local,path=/,mount_tag=hostroot,security_model=passthrough,id=hostroot,multidevs=remap \
    < /dev/null || rc=$?
rm -f "$inner"
[ "$rc" -eq 0 ] || echo "vcan-vm: qemu ended with status $rc (124: VCAN_VM_TIMEOUT)" >&2
if [ ! -f "$status" ]; then
    echo "vcan-vm: the VM ended without running the command to its end (boot or 9p failure)" >&2
    exit 1
fi
code=$(cat "$status"); rm -f "$status"
exit "$code"
