#!/usr/bin/env bash
# run_vivid_vm.sh CHECK_BINARY WORK_DIR — boots a QEMU x86-64 VM on Debian's kernel with a
# busybox initramfs built here (in WORK_DIR, the build tree), loads vivid and its
# dependencies, runs CHECK_BINARY (impasto-vivid-check) against /dev/video0 and reads its
# result back over the serial console (WORK_DIR/serial.log).
# Exit 0 on VIVID-RESULT PASS, 1 on FAIL or no result, 77 (CTest skip) when the VM cannot
# start here: no qemu-system-x86_64, no readable kernel with a vivid module, no static
# busybox or cpio.  Debian packages: qemu-system-x86 linux-image-amd64 busybox-static cpio.
set -euo pipefail
check_bin="$1"
work="$2"

skip() { echo "vivid test SKIPPED: $*" >&2; exit 77; }
fail() { echo "vivid test FAILED: $*" >&2; exit 1; }

qemu="$(command -v qemu-system-x86_64 || true)"
[ -n "$qemu" ] || skip "no qemu-system-x86_64 (Debian package qemu-system-x86)"
command -v cpio >/dev/null || skip "no cpio (Debian package cpio)"
busybox=""
for b in /bin/busybox /usr/bin/busybox; do
  if [ -x "$b" ] && ! ldd "$b" >/dev/null 2>&1; then busybox="$b"; break; fi  # static only
done
[ -n "$busybox" ] || skip "no statically linked busybox (Debian package busybox-static)"

# The newest kernel image whose module tree holds vivid.
kver=""
for img in $(ls -1 /boot/vmlinuz-* 2>/dev/null | sort -V -r); do
  v="${img#/boot/vmlinuz-}"
  if [ -r "$img" ] && grep -q '/vivid.ko' "/lib/modules/$v/modules.dep" 2>/dev/null; then
    kver="$v"; break
  fi
done
[ -n "$kver" ] || skip "no readable /boot/vmlinuz-* with a vivid module in /lib/modules (Debian package linux-image-amd64)"
moddir="/lib/modules/$kver"

rm -rf "$work"
root="$work/root"
mkdir -p "$root"/{bin,dev,proc,sys,tmp,lib64} "$root/lib/modules/$kver"
cp "$busybox" "$root/bin/busybox"

# vivid and its dependencies, in load order: depmod lists a module's dependencies so that
# loading them last-to-first satisfies each before its users.
vivid_rel="$(grep -o '^[^:]*/vivid\.ko[^:]*' "$moddir/modules.dep" | head -1)"
deps="$(grep "^$vivid_rel:" "$moddir/modules.dep" | cut -d: -f2)"
order=""
for d in $deps; do order="$d $order"; done
order="$order $vivid_rel"
: > "$root/modules.order"
for m in $order; do
  mkdir -p "$root/lib/modules/$kver/$(dirname "$m")"
  case "$m" in  # busybox insmod wants plain .ko
    *.xz) xz -dc "$moddir/$m" > "$root/lib/modules/$kver/${m%.xz}"; m="${m%.xz}" ;;
    *.zst) zstd -qdc "$moddir/$m" > "$root/lib/modules/$kver/${m%.zst}"; m="${m%.zst}" ;;
    *) cp "$moddir/$m" "$root/lib/modules/$kver/$m" ;;
  esac
  echo "$m" >> "$root/modules.order"
done

# The check program and every shared library it loads, at the same paths.
cp "$check_bin" "$root/bin/impasto-vivid-check"
ldd "$check_bin" | grep -o '/[^ ]*' | sort -u | while read -r lib; do
  mkdir -p "$root$(dirname "$lib")"
  cp -L "$lib" "$root$lib"
done

cat > "$root/init" <<INIT
#!/bin/busybox sh
/bin/busybox --install -s /bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
echo "VIVID-BOOT kernel up at \$(cut -d' ' -f1 /proc/uptime) s"
for m in \$(cat /modules.order); do
  # One video capture node only (node_types bit 0), so vivid is /dev/video0.
  case "\$m" in */vivid.ko) args="n_devs=1 node_types=0x1" ;; *) args="" ;; esac
  insmod "/lib/modules/$kver/\$m" \$args || echo "VIVID-BOOT insmod \$m failed"
done
i=0; while [ ! -e /dev/video0 ] && [ \$i -lt 50 ]; do sleep 0.1; i=\$((i+1)); done
echo "VIVID-BOOT vivid loaded at \$(cut -d' ' -f1 /proc/uptime) s"
/bin/impasto-vivid-check /dev/video0
echo "VIVID-EXIT \$? at \$(cut -d' ' -f1 /proc/uptime) s"
poweroff -f
INIT
chmod +x "$root/init"
(cd "$root" && find . | cpio -o -H newc --quiet) > "$work/initramfs.cpio"
rm -rf "$root"  # the archive holds it all; keep the build tree small
echo "initramfs: $(du -h "$work/initramfs.cpio" | cut -f1), kernel $kver"

# TCG (pure emulation) by default: it works everywhere, and a /dev/kvm that opens is no
# promise that KVM works (nested virtualisation here hung the guest before its first line).
# IMPASTO_VIVID_ACCEL=kvm opts in where KVM is known to work.
accel="${IMPASTO_VIVID_ACCEL:-tcg}"
log="$work/serial.log"
start=$(date +%s.%N)
# -no-reboot + panic=-1: a kernel panic ends the VM instead of hanging the test.
timeout 150 "$qemu" -M pc -accel "$accel" -m 512M -smp 1 -display none -monitor none \
  -no-reboot -serial "file:$log" -kernel "/boot/vmlinuz-$kver" -initrd "$work/initramfs.cpio" \
  -append "console=ttyS0 panic=-1 quiet" || echo "qemu exited with $?"
end=$(date +%s.%N)
tr -d '\r' < "$log" | grep -E '^(VIVID-|impasto capture:)' || true
awk -v s="$start" -v e="$end" -v a="$accel" 'BEGIN { printf "VM boot to result: %.1f s (%s)\n", e - s, a }'
grep -q '^VIVID-RESULT PASS' <(tr -d '\r' < "$log") && exit 0
tail -30 "$log" >&2
fail "no VIVID-RESULT PASS on the serial console ($log)"
