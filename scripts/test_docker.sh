#!/usr/bin/env bash
# Build the three floejam images and run a coupled scenario with docker-compose, on a machine that
# starts with no Docker engine and cannot pull images (what `make test-docker` runs; needs root).
#
#   scripts/test_docker.sh
#
#  1. installs Debian's docker.io, docker-compose and debootstrap when they are missing (retried;
#     services are kept from starting, so no system engine appears);
#  2. starts a private dockerd (no iptables, no bridge) whose socket, pid file, exec root and data
#     root all live in one temporary folder, and stops it and removes the folder on exit;
#  3. makes the base images from a debootstrap of bookworm (minbase + python3, python3-venv and the
#     OpenMP runtime; a second one adds g++ for the engine's build stage) and `docker import`;
#  4. builds the dem, hydraulics and orchestrator images with `--network host`, handing the CA
#     bundle pip uses on this machine to the build as a secret (never stored in a layer);
#  5. starts a container from each image and checks what each image holds (and that no layer of
#     any image holds the CA bundle);
#  6. checks the compose files and the compose plumbing, always with the loopback override: host
#     network, endpoints on 127.0.0.1 only;
#  7. starts the nodes as compose services and probes their liveliness over loopback Zenoh;
#  8. runs the default scenario (scenarios/default.toml: the spin-up, then every design) with
#     `docker-compose up`: the real DEM node, the hydraulics node and the orchestrator, one
#     container each; checks every container's exit status and the run folder
#     (docker/check_run_folder.py), and that the ice reached the piers.
# It prints the time of each phase and `N passed, N failed, N skipped`; exit status 1 on a failure,
# with the phase that failed named. Every wait is bounded.
#
# Environment:
#   FLOEJAM_DOCKER_SCENARIO  scenario file under scenarios/ to run (default default.toml;
#                            compose_check.toml is a two-minute cut-down of it for a quick look)
#   FLOEJAM_DOCKER_LOGS      folder for the logs and the copied run folder of this run
#                            (default runs/test-docker in the repository; emptied at the start)
#   FLOEJAM_DOCKER_CACHE     unset by default: everything is built from nothing in a temporary
#                            folder. Set to a folder to keep the base tarballs and the engine's data
#                            root there, so a later run reuses layers and pip's downloads.
#   FLOEJAM_DOCKER_NICE      default 10: niceness of the engine, so of every build and container
#   FLOEJAM_DOCKER_RUN_TIMEOUT_S  default 900: wall-clock limit of the scenario run
#   FLOEJAM_PIP_CA           CA bundle handed to pip in the builds (default: the one pip uses here)
#   CMAKE_BUILD_PARALLEL_LEVEL  when set, passed to the engine's compile in the DEM image build
#   TMPDIR                   where the temporary folder goes (default /var/tmp)
set -euo pipefail

repo=$(cd "$(dirname "$0")/.." && pwd)
cache=${FLOEJAM_DOCKER_CACHE:-}
logs=${FLOEJAM_DOCKER_LOGS:-$repo/runs/test-docker}
nice_level=${FLOEJAM_DOCKER_NICE:-10}
scenario=${FLOEJAM_DOCKER_SCENARIO:-default.toml}
run_timeout=${FLOEJAM_DOCKER_RUN_TIMEOUT_S:-900}
project=floejamtest
tag=test
suite=bookworm
t_start=$(date +%s)

passed=0; failed=0; skipped=0
# The clean-up writes here even when it interrupts a command whose output goes to a log.
exec 3>&1 4>&2
say() { echo "test_docker: $*"; }
phase_name=""
die() {
  failed=$((failed + 1))
  echo "test_docker: ERROR in phase '${phase_name:-setup}': $*" >&2
  exit 1
}

[ "$(id -u)" = 0 ] || die "needs root (it installs packages and runs its own Docker engine)"
[ -f "$repo/scenarios/$scenario" ] || die "no scenario $repo/scenarios/$scenario"
host_python=$(command -v python3 || true)
[ -n "$host_python" ] || die "python3 is needed on the host (it checks the run folder)"

# ---- results and phase timings ----------------------------------------------------------------
declare -a timings=()
check_ok() { passed=$((passed + 1)); say "ok: $*"; }
check_fail() { failed=$((failed + 1)); echo "test_docker: FAILED [$phase_name]: $*" >&2; }
check_skip() { skipped=$((skipped + 1)); say "SKIPPED: $*"; }
phase_t0=0
phase() {
  phase_end
  phase_name=$1; phase_t0=$(date +%s)
  say "--- $phase_name ($(( phase_t0 - t_start )) s since the start)"
}
phase_end() {
  if [ -n "$phase_name" ]; then
    timings+=("$(printf '%-34s %5d s' "$phase_name" $(( $(date +%s) - phase_t0 )))")
  fi
}

# ---- clean-up of everything this script starts ------------------------------------------------
work=""
dockerd_pid=""
compose_up=0
mounted_proc=""
policy_rc=""
child=""
tail_pid=""
# Long steps run in the background and are waited for, so that a signal interrupts the wait at
# once (bash runs traps only between foreground commands) and the clean-up can stop the step.
run_child() { "$@" & child=$!; local rc=0; wait "$child" || rc=$?; child=""; return $rc; }
run_logged() { local log=$1; shift; "$@" >>"$log" 2>&1 & child=$!; local rc=0; wait "$child" || rc=$?; child=""; return $rc; }
# retry ATTEMPTS PAUSE_S WHAT CMD...: for the steps that go to the network (apt, debootstrap).
retry() {
  local attempts=$1 pause=$2 what=$3 i rc=0; shift 3
  for i in $(seq "$attempts"); do
    rc=0; "$@" || rc=$?
    [ $rc = 0 ] && return 0
    [ "$i" -lt "$attempts" ] || break
    say "$what failed (status $rc), attempt $i of $attempts; again in $pause s"
    run_child sleep "$pause"
  done
  return $rc
}
cleanup() {
  local rc=$?
  set +e
  exec 1>&3 2>&4
  local failed_phase=$phase_name
  phase_end
  phase_name="clean-up"
  if [ -n "$tail_pid" ]; then kill "$tail_pid" 2>/dev/null; wait "$tail_pid" 2>/dev/null; fi
  if [ -n "$child" ]; then
    kill "$child" 2>/dev/null
    wait "$child" 2>/dev/null
  fi
  if [ -n "$policy_rc" ]; then rm -f "$policy_rc"; fi
  if [ $compose_up = 1 ] && [ -n "$dockerd_pid" ] && kill -0 "$dockerd_pid" 2>/dev/null; then
    timeout 60 "${compose_cmd[@]}" down --volumes --remove-orphans --timeout 10 >/dev/null 2>&1
  fi
  if [ -n "$mounted_proc" ]; then umount "$mounted_proc" 2>/dev/null; fi
  if [ -n "$dockerd_pid" ] && kill -0 "$dockerd_pid" 2>/dev/null; then
    # Containers first (none should be left), then the engine, which stops its own containerd.
    timeout 60 docker ps -aq 2>/dev/null | xargs -r timeout 60 docker rm -f >/dev/null 2>&1
    kill "$dockerd_pid"
    for _ in $(seq 60); do kill -0 "$dockerd_pid" 2>/dev/null || break; sleep 0.5; done
    if kill -0 "$dockerd_pid" 2>/dev/null; then
      echo "test_docker: dockerd did not stop within 30 s, killing it" >&2
      kill -9 "$dockerd_pid"
    fi
    wait "$dockerd_pid" 2>/dev/null
  fi
  if [ -n "$work" ]; then
    # The engine may leave mounts (its network namespace, overlays) under its folders.
    awk -v d="$work/" 'index($2, d) == 1 {print $2}' /proc/mounts | sort -r | xargs -r -n1 umount -l
    rm -rf "$work"
  fi
  echo
  say "phase timings"
  for line in "${timings[@]}"; do echo "  $line"; done
  echo "  $(printf '%-34s %5d s' total $(( $(date +%s) - t_start )))"
  [ $rc = 0 ] && [ $failed -gt 0 ] && rc=1
  if [ $rc != 0 ] && [ $failed = 0 ]; then
    failed=1
    echo "test_docker: FAILED: stopped in phase '${failed_phase:-setup}' (exit status $rc)" >&2
  fi
  if [ -d "$logs" ]; then say "logs of this run: $logs"; fi
  echo "test_docker: $passed passed, $failed failed, $skipped skipped"
  exit $rc
}
trap cleanup EXIT
trap 'exit 130' INT TERM HUP

# The logs folder is emptied only when it is one this script made (or empty), never a folder of
# someone else's that FLOEJAM_DOCKER_LOGS happens to name.
if [ -d "$logs" ] && [ -n "$(ls -A "$logs")" ] && [ ! -e "$logs/.test-docker-logs" ]; then
  die "FLOEJAM_DOCKER_LOGS=$logs holds files this script did not write; name an empty or new folder"
fi
rm -rf "$logs"; mkdir -p "$logs"; : >"$logs/.test-docker-logs"

# ---- 1. packages ------------------------------------------------------------------------------
phase "packages"
need=()
[ -x /usr/sbin/dockerd ] && [ -x /usr/bin/docker ] || need+=(docker.io)
command -v docker-compose >/dev/null || need+=(docker-compose)
command -v debootstrap >/dev/null || need+=(debootstrap debian-archive-keyring)
command -v flock >/dev/null || need+=(util-linux)
if [ ${#need[@]} -gt 0 ]; then
  say "installing ${need[*]} (log: $logs/apt.log)"
  # With their recommended packages, as Debian installs them (AppArmor's parser among them, which
  # the engine needs on a kernel with AppArmor). Installing docker.io would start the system's
  # engine and containerd; this test runs its own, so no service may start during the install
  # (policy-rc.d, honoured by invoke-rc.d and deb-systemd-invoke), unless the machine has a
  # policy of its own.
  if [ ! -e /usr/sbin/policy-rc.d ]; then
    policy_rc=/usr/sbin/policy-rc.d
    printf '#!/bin/sh\n# written by floejam scripts/test_docker.sh for the duration of an install\nexit 101\n' >"$policy_rc"
    chmod 755 "$policy_rc"
  fi
  apt_opts=(-o Acquire::Retries=3 -o Acquire::http::Timeout=60 -o DPkg::Lock::Timeout=120)
  retry 3 20 "apt-get update" run_logged "$logs/apt.log" timeout 600 apt-get "${apt_opts[@]}" update \
    || { tail -20 "$logs/apt.log" >&2; die "apt-get update failed three times (log: $logs/apt.log)"; }
  retry 3 20 "apt-get install" run_logged "$logs/apt.log" timeout 900 \
      env DEBIAN_FRONTEND=noninteractive NEEDRESTART_MODE=l apt-get "${apt_opts[@]}" install -y \
      "${need[@]}" ca-certificates \
    || { tail -20 "$logs/apt.log" >&2; die "apt-get install ${need[*]} failed three times (log: $logs/apt.log)"; }
  if [ -n "$policy_rc" ]; then rm -f "$policy_rc"; policy_rc=""; fi
fi
# Debian's client matches Debian's engine and has BuildKit built in; another client earlier on
# PATH may need a buildx plugin that is not installed.
export PATH="/usr/bin:/usr/sbin:$PATH"
say "$(docker --version); $(docker-compose --version)"

# Two free loopback ports for the nodes, so that the run never meets another Zenoh on this machine.
read -r dem_port hydraulics_port < <("$host_python" -c '
import socket
socks = [socket.socket() for _ in range(2)]
for s in socks:
    s.bind(("127.0.0.1", 0))
print(*(s.getsockname()[1] for s in socks))')
export FLOEJAM_DEM_PORT=$dem_port FLOEJAM_HYDRAULICS_PORT=$hydraulics_port
compose_cmd=(env FLOEJAM_TAG=$tag docker-compose --ansi never --project-name $project
             --project-directory "$repo/docker"
             -f "$repo/docker/compose.yaml" -f "$repo/docker/compose.loopback.yaml")
compose() { "${compose_cmd[@]}" "$@"; }

# ---- 2. a private engine ----------------------------------------------------------------------
phase "start dockerd"
work=$(mktemp -d "${TMPDIR:-/var/tmp}/floejam-docker.XXXXXX")
if [ -n "$cache" ]; then
  mkdir -p "$cache"
  # Two engines on one data root would corrupt it.
  exec 9>"$cache/.lock"
  flock -n 9 || die "another test_docker.sh is running with $cache"
  data_root=$cache/docker; tarballs=$cache
else
  data_root=$work/docker; tarballs=$work
fi
export DOCKER_HOST="unix://$work/docker.sock"
export DOCKER_BUILDKIT=1
# nice applies to the engine and so to every build step and container it starts. The containerd
# namespaces keep it apart from a system containerd, should one be running.
nice -n "$nice_level" /usr/sbin/dockerd \
  --iptables=false --ip6tables=false --ip-masq=false --bridge=none \
  --containerd-namespace floejam-test --containerd-plugins-namespace floejam-test-plugins \
  --data-root "$data_root" --exec-root "$work/exec" --pidfile "$work/dockerd.pid" \
  --host "$DOCKER_HOST" >"$logs/dockerd.log" 2>&1 &
dockerd_pid=$!
for _ in $(seq 120); do
  timeout 5 docker version >/dev/null 2>&1 && break
  kill -0 "$dockerd_pid" 2>/dev/null || { tail -20 "$logs/dockerd.log" >&2; die "dockerd exited (log: $logs/dockerd.log)"; }
  sleep 0.5
done
timeout 5 docker version >/dev/null 2>&1 || { tail -20 "$logs/dockerd.log" >&2; die "dockerd did not answer within 60 s"; }
say "dockerd $(docker version --format '{{.Server.Version}}') on $DOCKER_HOST (pid $dockerd_pid), storage $(docker info --format '{{.Driver}}'), data root $data_root"

# ---- 3. base images ---------------------------------------------------------------------------
phase "base image (debootstrap)"
base_tar="$tarballs/base-$suite.tar"
build_tar="$tarballs/base-build-$suite.tar"
debootstrap_once() {  # root
  rm -rf "$1"; mkdir -p "$1"
  run_logged "$logs/debootstrap.log" timeout 900 \
    debootstrap --variant=minbase --include=python3,python3-venv,libgomp1 "$suite" "$1"
}
if [ ! -s "$base_tar" ]; then
  root="$work/rootfs"
  say "debootstrap --variant=minbase $suite (default mirror; log: $logs/debootstrap.log)"
  retry 3 20 "debootstrap" debootstrap_once "$root" \
    || { tail -20 "$logs/debootstrap.log" >&2; die "debootstrap failed three times (log: $logs/debootstrap.log)"; }
  rm -rf "$root"/var/lib/apt/lists/* "$root"/var/cache/apt/archives/*.deb
  tar -C "$root" -cf "$base_tar.part" . && mv "$base_tar.part" "$base_tar"
  rm -rf "$root"
else
  say "using the cached $base_tar"
fi
phase "build base image (g++)"
if [ ! -s "$build_tar" ] || [ "$build_tar" -ot "$base_tar" ]; then
  # The build base is the base plus a compiler, so Python is the same in both.
  root="$work/rootfs-build"; rm -rf "$root"; mkdir -p "$root"
  tar -C "$root" -xf "$base_tar"
  cp /etc/resolv.conf "$root/etc/resolv.conf"
  mount -t proc proc "$root/proc" && mounted_proc="$root/proc"
  say "adding g++, make, cmake and the Python headers for the engine's build stage (log: $logs/build-base.log)"
  retry 3 20 "apt-get in the build base" run_logged "$logs/build-base.log" timeout 900 chroot "$root" sh -c '
      apt-get -o Acquire::Retries=3 -o Acquire::http::Timeout=60 update -qq &&
      DEBIAN_FRONTEND=noninteractive apt-get -o Acquire::Retries=3 -o Acquire::http::Timeout=60 \
        install -y -qq --no-install-recommends g++ make cmake python3-dev' \
    || { tail -20 "$logs/build-base.log" >&2; die "installing the compiler in the build base failed three times"; }
  umount "$root/proc" && mounted_proc=""
  rm -rf "$root"/var/lib/apt/lists/* "$root"/var/cache/apt/archives/*.deb
  : >"$root/etc/resolv.conf"
  tar -C "$root" -cf "$build_tar.part" . && mv "$build_tar.part" "$build_tar"
  rm -rf "$root"
else
  say "using the cached $build_tar"
fi
import_base() {  # tarball image: re-import when the tarball is newer than the image
  local tar=$1 image=$2 label
  label=$(stat -c %Y "$tar")
  if [ "$(docker image inspect -f '{{index .Config.Labels "floejam.tarball"}}' "$image" 2>/dev/null)" != "$label" ]; then
    run_child timeout 600 docker import --change "LABEL floejam.tarball=$label" --change "ENV LANG=C.UTF-8" \
      --change 'CMD ["/bin/sh"]' "$tar" "$image" >/dev/null || die "docker import of $tar failed"
  fi
}
import_base "$base_tar" floejam-base:$suite
import_base "$build_tar" floejam-base-build:$suite
say "floejam-base:$suite: $(timeout 120 docker run --rm --network none floejam-base:$suite python3 --version)"

# ---- 4. the three images ----------------------------------------------------------------------
ca=${FLOEJAM_PIP_CA:-${PIP_CERT:-}}
if [ -z "$ca" ]; then
  ca=$("$host_python" -m pip config get global.cert 2>/dev/null || true)
fi
[ -n "$ca" ] || ca=/etc/ssl/certs/ca-certificates.crt
secret=()
if [ -s "$ca" ]; then
  secret=(--secret "id=pip_ca,src=$ca")
  say "pip in the builds trusts $ca (build-time secret)"
else
  ca=""
  say "no CA bundle found; pip in the builds uses its own"
fi
# A failed pip download is retried once (the build resumes from its cached layers); any other
# failure is reported at once.
network_trouble='ConnectionError|ReadTimeout|Read timed out|Temporary failure in name resolution|Connection reset|Connection refused|HTTPSConnectionPool|ProtocolError|IncompleteRead|Max retries exceeded'
build_image() {  # name [extra docker build args]
  local name=$1 attempt rc; shift
  phase "build $name image"
  local log="$logs/build-$name.log"
  for attempt in 1 2; do
    rc=0
    run_logged "$log" timeout 1500 \
      docker build --network host --progress plain "${secret[@]}" \
      --build-arg BASE_IMAGE=floejam-base:$suite "$@" \
      -f "$repo/docker/$name.Dockerfile" -t floejam/$name:$tag "$repo" || rc=$?
    [ $rc = 0 ] && break
    if [ $attempt = 1 ] && grep -Eq "$network_trouble" "$log"; then
      say "building the $name image failed on the network (status $rc); once more"
      continue
    fi
    tail -40 "$log" >&2
    die "building the $name image failed (status $rc; log: $log)"
  done
  say "floejam/$name:$tag: $(docker image inspect -f '{{.Size}}' floejam/$name:$tag | awk '{printf "%.0f MB", $1/1e6}')"
}
dem_args=(--build-arg BUILD_BASE_IMAGE=floejam-base-build:$suite)
if [ -n "${CMAKE_BUILD_PARALLEL_LEVEL:-}" ]; then
  dem_args+=(--build-arg "CMAKE_BUILD_PARALLEL_LEVEL=$CMAKE_BUILD_PARALLEL_LEVEL")
fi
build_image dem "${dem_args[@]}"
build_image hydraulics
build_image orchestrator

# ---- 5. a container from each image -----------------------------------------------------------
drun() { timeout 120 docker run --rm --network none "$@"; }
phase "image checks"
for name in dem hydraulics orchestrator; do
  image=floejam/$name:$tag
  if out=$(drun "$image" --version 2>&1); then
    check_ok "$name: floejam --version"
    echo "$out" | sed 's/^/    /'
  else
    check_fail "$name: floejam --version exited non-zero: $out"
    continue
  fi
  # Each node image holds its own model and not the other one's.
  case $name in
    dem) want=floejam-dem; unwanted=floejam-hydraulics ;;
    hydraulics) want=floejam-hydraulics; unwanted=floejam-dem ;;
    orchestrator) want=""; unwanted="floejam-dem floejam-hydraulics" ;;
  esac
  for dist in $want; do
    if echo "$out" | grep -q "$dist: [0-9]"; then check_ok "$name: $dist installed"
    else check_fail "$name: $dist is not installed"; fi
  done
  for dist in $unwanted; do
    if echo "$out" | grep -q "$dist: not installed"; then check_ok "$name: $dist absent"
    else check_fail "$name: $dist should not be in this image"; fi
  done
  # No compiler in an image that runs, the engine's included (its compiler stayed in the build stage).
  if cc_found=$(drun --entrypoint sh "$image" -c \
      'for c in cc gcc g++ c++ clang; do command -v $c; done; true') && [ -z "$cc_found" ]; then
    check_ok "$name: no compiler in the image"
  else
    check_fail "$name: compiler found in the image: $cc_found"
  fi
  if drun --entrypoint sh "$image" -c \
      'test ! -e /run/secrets/pip_ca && test -z "${PIP_CERT:-}"'; then
    check_ok "$name: no /run/secrets/pip_ca and no PIP_CERT in the image"
  else
    check_fail "$name: the build-time CA bundle is visible in the image"
  fi
  n_suites=$(drun --entrypoint python "$image" -c \
    "from importlib.metadata import entry_points; print(len(entry_points(group='floejam.verify')))")
  if [ "$n_suites" -gt 0 ]; then
    if out=$(drun "$image" verify --list 2>&1); then
      check_ok "$name: floejam verify --list ($n_suites suite(s))"
      echo "$out" | head -20 | sed 's/^/    /'
    else
      check_fail "$name: floejam verify --list exited non-zero: $out"
    fi
  else
    say "$name: no verification suite installed, verify --list not run"
  fi
done
# The CA bundle was a build-time secret: no layer of any image may hold a file with its content
# (every layer as `docker save` writes it, deleted files included, not only the final tree).
if [ -n "$ca" ]; then
  # (A file, not a here-document: a background command's standard input is /dev/null.)
  cat >"$work/scan_layers.py" <<'PYEOF'
import hashlib, subprocess, sys, tarfile
ca = open(sys.argv[1], "rb").read()
digest, size = hashlib.sha256(ca).digest(), len(ca)
found, layers = [], 0
for image in sys.argv[2:]:
    save = subprocess.Popen(["docker", "save", image], stdout=subprocess.PIPE)
    with tarfile.open(fileobj=save.stdout, mode="r|") as outer:
        for member in outer:
            if not member.isfile() or not member.name.endswith(".tar"):
                continue
            layers += 1
            with tarfile.open(fileobj=outer.extractfile(member), mode="r|") as layer:
                for f in layer:
                    if f.isfile() and (f.size == size or f.name.endswith("pip_ca")):
                        if hashlib.sha256(layer.extractfile(f).read()).digest() == digest \
                                or f.name.endswith("pip_ca"):
                            found.append(f"{image}: {member.name}: {f.name}")
    if save.wait() != 0:
        sys.exit(f"docker save {image} failed")
print("\n".join(found) if found else f"{layers} layers of {len(sys.argv) - 2} images searched")
sys.exit(1 if found else 0)
PYEOF
  if out=$(run_child timeout 600 "$host_python" "$work/scan_layers.py" "$ca" floejam/dem:$tag \
      floejam/hydraulics:$tag floejam/orchestrator:$tag 2>&1) && [ -n "$out" ]; then
    check_ok "no layer of the three images holds the CA bundle: $out"
  else
    check_fail "the CA bundle (or a pip_ca file) is in an image layer: $out"
  fi
fi
# `--version` reads metadata only: load the compiled engine itself, in the image without a compiler.
if out=$(drun --entrypoint python floejam/dem:$tag -c '
import sys, floejam.dem as dem
info = dem.build_info()
print(", ".join(f"{k}={info[k]}" for k in ("version", "build_type", "openmp", "threads_available")))
sys.exit(0 if info["openmp"] and info["build_type"] == "Release" else 1)' 2>&1); then
  check_ok "dem: the engine loads (OpenMP, Release): $out"
else
  check_fail "dem: the engine does not load, or was built without OpenMP or not as Release: $out"
fi

# ---- 6. compose ---------------------------------------------------------------------------------
phase "compose config"
if compose config --quiet; then
  check_ok "docker-compose accepts compose.yaml + compose.loopback.yaml"
else
  check_fail "docker-compose rejects compose.yaml + compose.loopback.yaml"
fi
say "node endpoints: dem tcp/127.0.0.1:$dem_port, hydraulics tcp/127.0.0.1:$hydraulics_port"

compose_up=1
if out=$(run_child timeout 120 "${compose_cmd[@]}" run --rm --no-deps orchestrator \
      validate -q "/scenarios/$scenario" 2>&1); then
  check_ok "orchestrator service validates the mounted /scenarios/$scenario: $(echo "$out" | tail -1)"
else
  check_fail "orchestrator service: floejam validate /scenarios/$scenario failed: $out"
fi

# Each service as compose starts it builds, through the protocol, a Zenoh configuration from the
# mounted loopback file (ZENOH_CONFIG) in peer mode with multicast scouting off.
for name in dem hydraulics orchestrator; do
  if out=$(run_child timeout 120 "${compose_cmd[@]}" run --rm --no-deps --entrypoint python $name -c '
import json, os, sys
from floejam.protocol.session import zenoh_config
conf = zenoh_config()
mode, multicast = json.loads(conf.get_json("mode")), json.loads(conf.get_json("scouting/multicast/enabled"))
print(os.environ["ZENOH_CONFIG"], mode, multicast)
sys.exit(0 if (mode, multicast) == ("peer", False) else 1)' 2>&1); then
    check_ok "$name service: Zenoh from ZENOH_CONFIG, peer mode, multicast scouting off"
  else
    check_fail "$name service: Zenoh settings not as the loopback override intends: $out"
  fi
done

# With every service on the host network, compose must not have made a network of its own.
if [ -z "$(docker network ls -q --filter "name=${project}_")" ]; then
  check_ok "compose created no container network (host network only)"
else
  check_fail "compose created a network: $(docker network ls --filter "name=${project}_" --format '{{.Name}}')"
fi

phase "compose plumbing"
# `compose run orchestrator`, the way docs/docker.md runs a scenario by hand, with stand-in
# commands in a throw-away override: the orchestrator writes into the run volume and exits with
# status 3, the nodes idle until they are stopped. This checks compose, the engine, host
# networking, the volume and the exit status, not floejam.
cat >"$work/plumbing.yaml" <<'YAML'
services:
  dem: {entrypoint: ["sleep"], command: ["300"]}
  hydraulics: {entrypoint: ["sleep"], command: ["300"]}
  orchestrator:
    entrypoint: ["sh", "-c"]
    command: ["mkdir -p /runs/plumbing && floejam --version > /runs/plumbing/version.txt && exit 3"]
YAML
rc=0; run_child timeout 180 "${compose_cmd[@]}" -f "$work/plumbing.yaml" run --rm orchestrator \
  >"$logs/plumbing.log" 2>&1 || rc=$?
runs_path=$(docker volume inspect -f '{{.Mountpoint}}' ${project}_runs 2>/dev/null || true)
if [ $rc = 3 ]; then check_ok "compose run returns the orchestrator's exit status (3)"
else check_fail "compose run returned $rc, not the orchestrator's 3 (see $logs/plumbing.log)"; fi
if [ -n "$runs_path" ] && grep -q '^floejam ' "$runs_path/plumbing/version.txt" 2>/dev/null; then
  check_ok "the orchestrator's output reached the run volume"
else
  check_fail "nothing from the orchestrator in the run volume ${project}_runs"
fi
# The copy-out of docs/docker.md, as another user than the one that wrote the files.
out_dir=$(mktemp -d "$work/out.XXXXXX"); chown 65534:65534 "$out_dir"
if drun --user 65534:65534 -v ${project}_runs:/runs:ro -v "$out_dir:/out" \
     --entrypoint cp floejam/orchestrator:$tag -r /runs/plumbing /out/ >/dev/null 2>&1 \
   && grep -q '^floejam ' "$out_dir/plumbing/version.txt"; then
  check_ok "the run folder can be copied out of the volume as another user"
else
  check_fail "copying the run folder out of the volume as another user failed"
fi
running=$(compose ps -q dem hydraulics 2>/dev/null | xargs -r docker inspect -f '{{.State.Running}}' | sort -u)
if [ "$running" = true ]; then check_ok "the node services were started with the orchestrator"
else check_fail "the node services did not start (running: ${running:-none})"; fi
timeout 120 "${compose_cmd[@]}" -f "$work/plumbing.yaml" down --volumes --remove-orphans --timeout 5 >/dev/null 2>&1
if [ -z "$(docker ps -aq)" ] && [ -z "$(docker volume ls -q --filter "name=${project}_")" ]; then
  check_ok "compose down removed the containers and the run volume"
else
  check_fail "containers or volumes left after compose down"
fi

phase "nodes under compose"
# Each node runs as its compose service, the orchestrator service sees its liveliness token over
# loopback Zenoh, and it stops cleanly on SIGTERM (status 143, or 0) rather than being killed when
# the grace period ends.
probe() {  # timeout_s [probe args]: the liveliness probe in the orchestrator service
  local t=$1; shift
  run_child timeout $((t + 60)) "${compose_cmd[@]}" run --rm --no-deps \
    -v "$repo/docker/probe_nodes.py:/tmp/probe_nodes.py:ro" --entrypoint python orchestrator \
    /tmp/probe_nodes.py --timeout-s "$t" --connect "tcp/127.0.0.1:$dem_port" \
    --connect "tcp/127.0.0.1:$hydraulics_port" "$@" dem hydraulics
}
run_child timeout 120 "${compose_cmd[@]}" up -d --no-build dem hydraulics >"$logs/nodes-up.log" 2>&1 \
  || check_fail "docker-compose up -d dem hydraulics failed (see $logs/nodes-up.log)"
if out=$(probe 60 2>&1); then
  check_ok "orchestrator service sees the liveliness of dem and hydraulics: $(echo "$out" | tail -1)"
else
  check_fail "orchestrator service does not see dem and hydraulics alive: $(echo "$out" | tail -3)"
fi
ids=$(compose ps -q dem hydraulics)
timeout 60 "${compose_cmd[@]}" stop dem hydraulics >/dev/null 2>&1 || true
for id in $ids; do
  name=$(docker inspect -f '{{index .Config.Labels "com.docker.compose.service"}}' "$id")
  status=$(docker inspect -f '{{.State.ExitCode}}' "$id")
  if [ "$status" = 143 ] || [ "$status" = 0 ]; then check_ok "$name node stopped cleanly on SIGTERM ($status)"
  else check_fail "$name node ended with status $status on SIGTERM (137: killed after the grace period)"; fi
done
# The probe can tell: with the nodes stopped it must not find them.
out=$(probe 3 2>&1) && rc=0 || rc=$?
if [ $rc = 1 ] && echo "$out" | grep -q "timed out after 3 s waiting for liveliness"; then
  check_ok "the liveliness probe times out once the nodes are stopped"
else
  check_fail "the liveliness probe with the nodes stopped: status $rc: $(echo "$out" | tail -2)"
fi
compose logs --no-color dem hydraulics >"$logs/nodes.log" 2>&1 || true
timeout 120 "${compose_cmd[@]}" down --volumes --remove-orphans --timeout 5 >/dev/null 2>&1

phase "scenario (docker-compose up)"
# The three services together, as `docker-compose up` starts them: the orchestrator runs the
# scenario against the two nodes and tells them to shut down at the end; `up` returns when all
# three containers have ended. Bounded: the run may take FLOEJAM_DOCKER_RUN_TIMEOUT_S, and the
# nodes 60 s more to end after the orchestrator has.
run_name=${scenario%.toml}
export FLOEJAM_SCENARIO="/scenarios/$scenario" FLOEJAM_RUN="$run_name"
say "docker-compose up: /scenarios/$scenario into /runs/$run_name (orchestrator output follows; all of it in $logs/scenario.log)"
: >"$logs/scenario.log"
"${compose_cmd[@]}" up --no-build --no-color >"$logs/scenario.log" 2>&1 &
child=$!; up_pid=$child
# Progress: the orchestrator's lines as they come.
tail -n +1 -f "$logs/scenario.log" --pid="$up_pid" 2>/dev/null | grep --line-buffered '^orchestrator' &
tail_pid=$!
state_of() { docker inspect -f '{{.State.Status}}' "$(compose ps -q "$1" 2>/dev/null | head -1)" 2>/dev/null || echo absent; }
deadline=$(( $(date +%s) + run_timeout ))
orchestrator_done=0
while kill -0 "$up_pid" 2>/dev/null; do
  if [ $orchestrator_done = 0 ] && [ "$(state_of orchestrator)" = exited ]; then
    orchestrator_done=1; deadline=$(( $(date +%s) + 60 ))
  fi
  if [ "$(date +%s)" -ge $deadline ]; then
    if [ $orchestrator_done = 1 ]; then
      check_fail "the nodes were still running 60 s after the orchestrator had ended; stopping them"
    else
      check_fail "the scenario did not end within $run_timeout s; stopping the services"
    fi
    timeout 60 "${compose_cmd[@]}" stop --timeout 10 >/dev/null 2>&1 || true
    break
  fi
  sleep 2
done
wait "$up_pid" 2>/dev/null || true; child=""
kill "$tail_pid" 2>/dev/null || true; wait "$tail_pid" 2>/dev/null || true; tail_pid=""
for name in orchestrator dem hydraulics; do
  id=$(compose ps -q $name 2>/dev/null | head -1)
  status=$([ -n "$id" ] && docker inspect -f '{{.State.ExitCode}}' "$id" 2>/dev/null || echo absent)
  if [ "$status" = 0 ]; then check_ok "$name container ended with status 0"
  else check_fail "$name container: exit status $status (log: $logs/scenario.log)"; fi
done
runs_path=$(docker volume inspect -f '{{.Mountpoint}}' ${project}_runs 2>/dev/null || true)
if [ -n "$runs_path" ] && [ -d "$runs_path/$run_name" ]; then
  # Kept with the logs whatever the outcome.
  cp -a "$runs_path/$run_name" "$logs/run" 2>/dev/null || true
fi
if [ -n "$runs_path" ] && "$host_python" "$repo/docker/check_run_folder.py" "$runs_path/$run_name"; then
  check_ok "run folder complete (docker/check_run_folder.py)"
else
  check_fail "run folder incomplete (see above; copy in $logs/run)"
fi
# Not a run of zeros: the real DEM node moved the ice to the piers and felt it there.
if [ -n "$runs_path" ] && out=$("$host_python" - "$runs_path/$run_name/summary.json" 2>&1 <<'PYEOF'
import json, sys
designs = json.load(open(sys.argv[1]))["designs"]
with_piers = {k: v for k, v in designs.items() if v.get("piers")}
print("; ".join(f"{k}: peak pier force {v['peak_force_N']:.3g} N, {v['ice_passed_floes']} floes passed"
                for k, v in with_piers.items()))
sys.exit(0 if with_piers and all(v["peak_force_N"] > 0 for v in with_piers.values()) else 1)
PYEOF
); then
  check_ok "the ice reached the piers: $out"
else
  check_fail "no pier force in a design with piers (or no such design): $out"
fi
# The orchestrator's own verdict on its folder, read where it wrote it.
if out=$(run_child timeout 120 "${compose_cmd[@]}" run --rm --no-deps --entrypoint python orchestrator -c "import sys
from floejam.orchestrator.runfolder import status
verdict = status('/runs/$run_name')
print(verdict)
sys.exit(0 if verdict == 'complete' else 1)" 2>&1); then
  check_ok "floejam.orchestrator.runfolder.status: complete"
else
  check_fail "floejam.orchestrator.runfolder.status of /runs/$run_name: $out"
fi
timeout 120 "${compose_cmd[@]}" down --volumes --remove-orphans --timeout 5 >/dev/null 2>&1
compose_up=0
phase_end; phase_name=""
