#!/usr/bin/env bash
# graspd quick start: installs the Debian 12 packages graspd needs, configures and
# builds it in ./build, then runs one job:
#   deploy/quickstart.sh demo   start graspd with bundled objects and ask it for grasps
#   deploy/quickstart.sh test   run the whole test suite (CTest)
# Re-running is cheap: apt and the build are incremental. All DDS traffic stays on
# loopback (deploy/cyclonedds-loopback.xml) unless CYCLONEDDS_URI says otherwise.
set -euo pipefail

job=${1:-}
case "$job" in
  demo|test|build) ;;
  *) echo "usage: $0 demo|test|build" >&2; exit 2 ;;
esac

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"

packages=(build-essential cmake pkg-config libeigen3-dev libassimp-dev assimp-testmodels
          cyclonedds-dev cyclonedds-tools nlohmann-json3-dev libgtest-dev libgmock-dev
          libbenchmark-dev libqhull-dev libfastrtps-dev libfastcdr-dev fastddsgen)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "== installing: ${missing[*]}"
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  "${sudo_cmd[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

jobs=$(nproc 2>/dev/null || echo 2)
echo "== configuring and building in $root/build"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$jobs"

case "$job" in
  build) ;;
  demo) exec "$root/deploy/demo.sh" ;;
  test)
    echo "== running the test suite"
    # Integration tests start their own graspd processes on private domain ids.
    ctest --test-dir build --output-on-failure -j "$jobs" --timeout 600
    ;;
esac
