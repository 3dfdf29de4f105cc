#!/usr/bin/env bash
# Installs robocot_jax into ./.venv on a fresh machine with Python 3.11.
# metaworld 3.1.1 pins mujoco==3.3.0; we run it on mujoco 3.6.0 (see pyproject comments), so it is
# installed with --no-deps after the project (its other dependencies are the project's).
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
if [ ! -x .venv/bin/python ]; then "$PY" -m venv .venv; fi
# CPU rendering needs OSMesa (MUJOCO_GL=osmesa); install it when we can.
if ! ldconfig -p 2>/dev/null | grep -q libOSMesa; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    (apt-get update -qq && apt-get install -y -qq libosmesa6 libgl1) >/dev/null 2>&1 \
      || echo "install.sh: could not install libosmesa6; CPU rendering tests will be skipped" >&2
  else
    echo "install.sh: libOSMesa not found; install libosmesa6 for CPU rendering" >&2
  fi
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[test]"
.venv/bin/python -m pip install -q --no-deps "metaworld==3.1.1"
.venv/bin/python -c "import metaworld, mujoco, jax; print('robocot_jax install ok: mujoco', mujoco.__version__, 'jax', jax.__version__)"
