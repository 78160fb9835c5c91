#!/usr/bin/env bash
# graspd demo: starts build/bin/graspd with the bundled objects (deploy/graspd.json:
# the paper's cylinder and sphere and assimp's Wuson mesh), asks it over DDS for
# grasps on each with graspctl plan, prints the ranked tables and stops graspd.
#
#   deploy/demo.sh                   (run by: deploy/quickstart.sh demo)
#   GRASPD_DEMO_DOMAIN=42 deploy/demo.sh
#
# DDS stays on loopback (deploy/cyclonedds-loopback.xml) unless CYCLONEDDS_URI
# names another configuration. GRASPD_BUILD_DIR selects the build tree (default build).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${GRASPD_BUILD_DIR:-$root/build}
graspd=$build/bin/graspd
graspctl=$build/bin/graspctl
config=$root/deploy/graspd.json
for exe in "$graspd" "$graspctl"; do
  [ -x "$exe" ] || { echo "demo: $exe not found; build first (deploy/quickstart.sh build)" >&2; exit 1; }
done
if [ ! -r /usr/share/assimp/models/OBJ/WusonOBJ.obj ]; then
  echo "demo: /usr/share/assimp/models/OBJ/WusonOBJ.obj missing; install assimp-testmodels" >&2
  exit 1
fi
export CYCLONEDDS_URI=${CYCLONEDDS_URI:-file://$root/deploy/cyclonedds-loopback.xml}

# A domain of its own: by default derived from this shell's pid, skipping any
# domain on which a graspd already answers.
domain=${GRASPD_DEMO_DOMAIN:-$((100 + $$ % 100))}
if [ -z "${GRASPD_DEMO_DOMAIN:-}" ]; then
  for _ in 1 2 3 4 5; do
    "$graspctl" status --domain "$domain" --timeout-ms 500 >/dev/null 2>&1 || break
    domain=$((100 + (domain - 99) % 100))
  done
fi

workdir=$(mktemp -d "${TMPDIR:-/tmp}/graspd-demo.XXXXXX")
graspd_pid=
stop() {
  local rc=$?
  if [ -n "$graspd_pid" ] && kill -0 "$graspd_pid" 2>/dev/null; then
    echo "== stopping graspd (pid $graspd_pid)"
    kill -TERM "$graspd_pid" 2>/dev/null || true
    wait "$graspd_pid" 2>/dev/null || true
  fi
  rm -rf "$workdir"
  exit "$rc"
}
trap stop EXIT
trap 'exit 130' INT TERM

echo "== starting graspd on DDS domain $domain ($CYCLONEDDS_URI)"
"$graspd" --config "$config" --domain "$domain" 2>"$workdir/graspd.log" &
graspd_pid=$!

# graspd loads its objects before it serves; wait until the catalogue holds them.
for _ in $(seq 1 120); do
  if ! kill -0 "$graspd_pid" 2>/dev/null; then
    echo "demo: graspd exited early:" >&2
    cat "$workdir/graspd.log" >&2
    exit 1
  fi
  count=$("$graspctl" objects --domain "$domain" --timeout-ms 1000 --json 2>/dev/null | grep -c '"kind"' || true)
  [ "${count:-0}" -ge 3 ] && break
  sleep 0.5
done
"$graspctl" status --domain "$domain"
echo
echo "== catalogue"
"$graspctl" objects --domain "$domain"

plan() {
  echo
  echo "== graspctl plan $*"
  "$graspctl" plan --domain "$domain" --mu 0.5 --candidates 10000 --top 5 --seed 1 "$@"
}
plan --object cylinder
# The paper's sphere case: the thumb on the upper cap, the other fingers on the
# lower half (a workspace in the object frame).
cat >"$workdir/sphere_workspace.json" <<'JSON'
{"fingers": [
  {"name": "thumb",  "box": {"min": [-1, -1, 0.3], "max": [1, 1, 1]}},
  {"name": "index",  "box": {"min": [-1, -1, -1], "max": [1, 1, 0]}},
  {"name": "middle", "box": {"min": [-1, -1, -1], "max": [1, 1, 0]}},
  {"name": "ring",   "box": {"min": [-1, -1, -1], "max": [1, 1, 0]}}]}
JSON
plan --object sphere --workspace "$workdir/sphere_workspace.json"
plan --object wuson

echo
sleep 1.1  # graspd republishes its status once a second: show the counts of these plans
"$graspctl" status --domain "$domain"
