#!/usr/bin/env bash
# Set up everything a fresh machine needs: system libraries, the virtual environment at .venv
# and the package with its development tools. Safe to run again; it installs only what is missing.
#   scripts/setup.sh            libraries for Exudyn, .venv, pip install -e .[dev,mpi,accel,symbolic] (MPI: the mpich wheel;
#                               JAX for the element scan; sympy for the symbolic models)
#   scripts/setup.sh --browser  also Debian's chromium (for the report's browser test)
set -euo pipefail
cd "$(dirname "$0")/.."

want_browser=0
[[ "${1:-}" == "--browser" ]] && want_browser=1

apt_packages=()
# Exudyn's module links libGL.so.1 and libX11.so.6 even when it runs headless.
ldconfig -p | grep -q 'libGL.so.1 ' || apt_packages+=(libgl1)
ldconfig -p | grep -q 'libX11.so.6 ' || apt_packages+=(libx11-6)
if [[ $want_browser == 1 ]] && ! command -v chromium >/dev/null 2>&1; then
  apt_packages+=(chromium)
fi
if [[ ${#apt_packages[@]} -gt 0 ]]; then
  if command -v apt-get >/dev/null 2>&1 && [[ $(id -u) == 0 ]]; then
    echo "setup: installing ${apt_packages[*]} (apt-get)"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${apt_packages[@]}" >/dev/null
  else
    echo "setup: please install the system packages: ${apt_packages[*]}" >&2
  fi
fi

python=${PYTHON:-python3}
if [[ ! -x .venv/bin/python ]]; then
  echo "setup: creating .venv"
  "$python" -m venv .venv
fi
stamp=.venv/.installed
if [[ ! -f $stamp || pyproject.toml -nt $stamp ]]; then
  echo "setup: installing statetime and its dependencies into .venv"
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -e '.[dev,mpi,accel,symbolic]'
  touch "$stamp"
fi
