#!/usr/bin/env bash
# A FreeCAD lane in a Debian root: the whole suite inside a root built with debootstrap, whose
# freecad-python3 is the FreeCAD that release ships. The root is built once and reused while its
# stamp says it is complete; the repository's tracked and untracked files are copied into it
# afresh for every run. Needs root (or sudo). The first argument names the release; the rest,
# if any, go to pytest (tools/freecad_root_lane.sh forky tests/test_cad.py -k volume).
#   trixie  Debian 13: FreeCAD 1.0, Python 3.13, OpenCASCADE 7.8, Qt 5     (make test-freecad1)
#   forky   Debian 14: FreeCAD 1.1, Python 3.14, Qt 6 / PySide6, no openscad package
#                                                                          (make test-freecad-1.1)
#   CHOPPER_ROOT    where the root lives (default /var/tmp/chopper-SUITE-root)
#   CHOPPER_MIRROR  the Debian mirror debootstrap uses (default http://deb.debian.org/debian)
set -euo pipefail
suite_name=${1:?usage: $0 trixie|forky [pytest arguments]}
shift
repo=$(cd "$(dirname "$0")/.." && pwd)
root=${CHOPPER_ROOT:-/var/tmp/chopper-$suite_name-root}
mirror=${CHOPPER_MIRROR:-http://deb.debian.org/debian}
packages="freecad-python3 freecad xvfb xauth fonts-dejavu-core python3-venv python3-pip python3-dev make git prusa-slicer"
case $suite_name in
  trixie) label="FreeCAD 1.0 lane"; packages="$packages openscad"; display=199 ;;
  # forky: Debian 12's debootstrap has no script of its own for it (sid's serves), forky has
  # no openscad package, and a testing snapshot's Release file may be past its Valid-Until
  forky) label="FreeCAD 1.1 lane"; display=299 ;;
  *) echo "$0: unknown release '$suite_name' (trixie for FreeCAD 1.0, forky for 1.1)" >&2; exit 2 ;;
esac
stamp="$root/.chopper-root-ready"
sudo=""
[ "$(id -u)" = 0 ] || sudo=sudo

# One run at a time per root: a second run would delete the first one's copy of the repository
# (its working directory: the 1.0 lane's pytest then failed in os.getcwd()) and unmount its
# /proc. A second run waits for the first (flock -o: the lock is not inherited by the suite).
if [ -z "${CHOPPER_ROOT_LOCKED:-}" ]; then
  $sudo mkdir -p "$(dirname "$root")"
  if ! flock -n "$root.lock" true; then echo "$label: waiting for another run in $root"; fi
  CHOPPER_ROOT_LOCKED=1 exec flock -o "$root.lock" bash "$0" "$suite_name" "$@"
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

apt_in_root() {  # apt-get in the root, with a snapshot's stale Valid-Until accepted
  in_root apt-get -o Acquire::Check-Valid-Until=false "$@"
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
  echo "$label: building a Debian $suite_name root in $root"
  if ! command -v debootstrap >/dev/null; then
    $sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq debootstrap
  fi
  $sudo rm -rf --one-file-system "$root"
  $sudo debootstrap --variant=minbase "$suite_name" "$root" "$mirror" \
    /usr/share/debootstrap/scripts/sid >/dev/null
  copy_host_trust
  mount_system
  apt_in_root update -qq
  apt_in_root install -y -qq --no-install-recommends ca-certificates >/dev/null
  apt_in_root install -y -qq $packages >/dev/null
  in_root update-ca-certificates >/dev/null
  unmount_all
  $sudo touch "$stamp"
  echo "$label: root ready in $(( $(date +%s) - start )) s"
else
  copy_host_trust
  echo "$label: reusing the root in $root"
fi

# the repository as git sees it (tracked and untracked, not ignored), without the host's venv
$sudo rm -rf --one-file-system "$root/src/ChopperWorkbench"
$sudo mkdir -p "$root/src/ChopperWorkbench"
(cd "$repo" && git ls-files -z --cached --others --exclude-standard \
   | tar --null -T - --ignore-failed-read -cf - 2>/dev/null) | $sudo tar -xf - -C "$root/src/ChopperWorkbench"
mount_system
# a root built before a package joined the list gets it now (dpkg-query -W alone also succeeds
# for a package dpkg knows of but has not installed)
lacking=""
for package in $packages; do
  in_root dpkg-query -W -f='${db:Status-Abbrev}' "$package" 2>/dev/null | grep -q '^ii' \
    || lacking="$lacking $package"
done
if [ -n "$lacking" ]; then
  echo "$label: installing what the root lacks:$lacking"
  apt_in_root update -qq
  apt_in_root install -y -qq $lacking >/dev/null
fi
suite=$(date +%s)
# the venv lives outside the copy and is kept; make reinstalls into it when pyproject.toml is
# newer than its stamp (a fresh clone always is: about 20 s with pip's cache)
status=0
# X displays apart from the host's and the other lane's (.ci/run runs the lanes at once)
in_root env CHOPPER_FIRST_DISPLAY=$display make -C /src/ChopperWorkbench test VENV=/opt/chopper-venv \
  PYTEST_ARGS="$*" || status=$?
unmount_all
echo "$label: suite $(( $(date +%s) - suite )) s, whole lane $(( $(date +%s) - start )) s, exit $status"
exit $status
