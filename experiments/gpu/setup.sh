#!/usr/bin/env bash
# Source on the GPU machine (no network): installs the carried wheels (wheels/, made with
# `pip download --python-version 3.12 ...`) and the carried GL loaders (.gl/), and sets rendering to EGL.
# Usage: source experiments/gpu/setup.sh
# Make the carried files here first (this machine, ignored by git):
#   pip download --no-deps --only-binary=:all: --python-version 3.12 --platform manylinux2014_x86_64 \
#     --platform manylinux_2_17_x86_64 --platform manylinux_2_28_x86_64 -d wheels \
#     mujoco==3.6.0 mujoco-mjx==3.6.0 metaworld==3.1.1 gymnasium farama-notifications trimesh glfw PyOpenGL
#   (PyOpenGL: the device image lacks it, and without it `mujoco.Renderer` is silently absent: session 3)
#   pip download ... --platform manylinux_2_28_x86_64 -d /tmp/warpdl warp-lang==1.11.1, then
#   split -b 46M -d the wheel into wheels_warp/p0/warp_part_00, p1/warp_part_01, p2/warp_part_02
#   .gl/: the device README's apt-get download of libvulkan1 libegl1 libglvnd0 libopengl0 libgl1 libglx0 libgles2
for f in .gl/*.deb; do [ -f "$f" ] && dpkg -x "$f" /; done
ldconfig 2>/dev/null || true
python3 -m pip install -q --no-deps --no-index wheels/*.whl 2>&1 | tail -2
export MUJOCO_GL=egl PYOPENGL_PLATFORM=egl PYTHONUNBUFFERED=1 PYTHONPATH="$PWD:${PYTHONPATH:-}"
export XLA_FLAGS="${XLA_FLAGS:-} --xla_gpu_triton_gemm_any=true"
export ROBOCOT_JAX_CACHE=/tmp/robocot_cache
# warp-lang (135 MB) travels in three parts (wheels_warp/p0..p2, one per call, gathered in /tmp/warp_parts
# while the machine stays warm); once all are there, install it.
mkdir -p /tmp/warp_parts
for p in wheels_warp/p*/warp_part_*; do [ -f "$p" ] && cp "$p" /tmp/warp_parts/; done
if [ -f /tmp/warp_parts/warp_part_02 ] && ! python3 -c "import warp" 2>/dev/null; then
  cat /tmp/warp_parts/warp_part_0* > /tmp/warp_lang-1.11.1-py3-none-manylinux_2_28_x86_64.whl
  python3 -m pip install -q --no-deps --no-index /tmp/warp_lang-1.11.1-py3-none-manylinux_2_28_x86_64.whl 2>&1 | tail -2
fi
