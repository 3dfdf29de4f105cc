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
# warp-lang travels in two parts (wheels_warp/a: rest.tar.xz = the wheel's files but its two shared libraries, and
# warp_so_xz_00; wheels_warp/b: warp_so_xz_01; together the xz of warp/bin/warp.so), one part per call, gathered
# in /tmp/warp_parts while the machine stays warm; once both are there, unpack into /tmp/warp_site.  warp-clang.so
# (warp's CPU-kernel compiler, 66 MB) is left out: on the GPU machine warp compiles for CUDA only.
#   make them here: unzip the wheel; xz -9 warp/bin/warp.so; tar cf - warp warp_lang-*.dist-info (both .so removed)
#   | xz > rest.tar.xz; split warp.so.xz at 6 MiB (`head -c` / `tail -c`)
mkdir -p /tmp/warp_parts
for p in wheels_warp/*/*; do [ -f "$p" ] && cp "$p" /tmp/warp_parts/; done
if [ -f /tmp/warp_parts/warp_so_xz_01 ] && [ ! -f /tmp/warp_site/warp/bin/warp.so ]; then
  mkdir -p /tmp/warp_site && tar xJf /tmp/warp_parts/rest.tar.xz -C /tmp/warp_site \
    && cat /tmp/warp_parts/warp_so_xz_0* | xz -d > /tmp/warp_site/warp/bin/warp.so
fi
[ -f /tmp/warp_site/warp/bin/warp.so ] && export PYTHONPATH="/tmp/warp_site:$PYTHONPATH"
