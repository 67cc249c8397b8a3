#!/usr/bin/env bash
# The FreeCAD 1.0 lane (`make test-freecad1`): the whole suite inside a Debian 13 (trixie) root,
# whose freecad-python3 is FreeCAD 1.0 on Python 3.13 and OpenCASCADE 7.8. The root is built once
# with debootstrap and reused while its stamp says it is complete; the repository's tracked and
# untracked files are copied into it afresh for every run. Needs root (or sudo). Arguments, if
# any, go to pytest (tools/freecad1_lane.sh tests/test_cad.py -k volume).
#   FREECAD1_ROOT   where the root lives (default /var/tmp/chopper-trixie-root)
#   FREECAD1_MIRROR the Debian mirror debootstrap uses (default http://deb.debian.org/debian)
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
root=${FREECAD1_ROOT:-/var/tmp/chopper-trixie-root}
mirror=${FREECAD1_MIRROR:-http://deb.debian.org/debian}
packages="freecad-python3 freecad openscad xvfb fonts-dejavu-core python3-venv python3-dev make git"
stamp="$root/.chopper-root-ready"
sudo=""
[ "$(id -u)" = 0 ] || sudo=sudo

# One run at a time per root: a second run would delete the first one's copy of the repository
# (its working directory: the 1.0 lane's pytest then failed in os.getcwd()) and unmount its
# /proc. A second run waits for the first (flock -o: the lock is not inherited by the suite).
if [ -z "${FREECAD1_LOCKED:-}" ]; then
  $sudo mkdir -p "$(dirname "$root")"
  if ! flock -n "$root.lock" true; then echo "FreeCAD 1.0 lane: waiting for another run in $root"; fi
  FREECAD1_LOCKED=1 exec flock -o "$root.lock" bash "$0" "$@"
fi

mounted=()
unmount_all() {
  for ((i = ${#mounted[@]} - 1; i >= 0; i--)); do
    $sudo umount -R "${mounted[i]}" 2>/dev/null || $sudo umount -lR "${mounted[i]}" || true
  done
  mounted=()
}
trap unmount_all EXIT

mount_system() {
  # proc, sys and dev for apt, multiprocessing (/dev/shm) and Xvfb; rslave so that unmounting
  # here never unmounts anything of the host's
  $sudo mount -t proc proc "$root/proc" && mounted+=("$root/proc")
  for fs in sys dev; do
    $sudo mount --rbind "/$fs" "$root/$fs" && $sudo mount --make-rslave "$root/$fs"
    mounted+=("$root/$fs")
  done
}

in_root() {
  $sudo chroot "$root" /usr/bin/env -i HOME=/root LANG=C.UTF-8 \
    PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin CI="${CI:-}" \
    DEBIAN_FRONTEND=noninteractive "$@"
}

copy_host_trust() {
  # package access here can go through a proxy with its own CA: without the host's
  # certificates and pip.conf, pip in the root fails with CERTIFICATE_VERIFY_FAILED
  $sudo mkdir -p "$root/usr/local/share/ca-certificates"
  if compgen -G "/usr/local/share/ca-certificates/*.crt" >/dev/null; then
    $sudo cp /usr/local/share/ca-certificates/*.crt "$root/usr/local/share/ca-certificates/"
  fi
  [ -f /etc/pip.conf ] && $sudo cp /etc/pip.conf "$root/etc/pip.conf"
  $sudo cp /etc/resolv.conf "$root/etc/resolv.conf" 2>/dev/null || true
}

# a run killed before its trap left its mounts: release them before anything is removed
for fs in dev sys proc; do
  if mountpoint -q "$root/$fs" 2>/dev/null; then $sudo umount -R "$root/$fs" || $sudo umount -lR "$root/$fs"; fi
done

start=$(date +%s)
if [ ! -f "$stamp" ]; then
  echo "FreeCAD 1.0 lane: building a Debian 13 root in $root"
  if ! command -v debootstrap >/dev/null; then
    $sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq debootstrap
  fi
  $sudo rm -rf --one-file-system "$root"
  $sudo debootstrap --variant=minbase trixie "$root" "$mirror" >/dev/null
  copy_host_trust
  mount_system
  in_root apt-get update -qq
  in_root apt-get install -y -qq --no-install-recommends ca-certificates >/dev/null
  in_root apt-get install -y -qq $packages >/dev/null
  in_root update-ca-certificates >/dev/null
  unmount_all
  $sudo touch "$stamp"
  echo "FreeCAD 1.0 lane: root ready in $(( $(date +%s) - start )) s"
else
  copy_host_trust
  echo "FreeCAD 1.0 lane: reusing the root in $root"
fi

# the repository as git sees it (tracked and untracked, not ignored), without the host's venv
$sudo rm -rf --one-file-system "$root/src/ChopperWorkbench"
$sudo mkdir -p "$root/src/ChopperWorkbench"
(cd "$repo" && git ls-files -z --cached --others --exclude-standard \
   | tar --null -T - --ignore-failed-read -cf - 2>/dev/null) | $sudo tar -xf - -C "$root/src/ChopperWorkbench"
mount_system
# a root built before a package joined the list gets it now
if ! in_root dpkg-query -W $packages >/dev/null 2>&1; then
  echo "FreeCAD 1.0 lane: installing what the root lacks of: $packages"
  in_root apt-get update -qq
  in_root apt-get install -y -qq $packages >/dev/null
fi
suite=$(date +%s)
# the venv lives outside the copy and is kept; make reinstalls into it when pyproject.toml is
# newer than its stamp (a fresh clone always is: about 20 s with pip's cache)
status=0
# X displays from :199, apart from the host's (.ci/run runs both lanes at once)
in_root env CHOPPER_FIRST_DISPLAY=199 make -C /src/ChopperWorkbench test VENV=/opt/chopper-venv \
  PYTEST_ARGS="$*" || status=$?
unmount_all
echo "FreeCAD 1.0 lane: suite $(( $(date +%s) - suite )) s, whole lane $(( $(date +%s) - start )) s, exit $status"
exit $status
