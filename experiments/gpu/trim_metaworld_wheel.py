"""Shrink the carried metaworld wheel for the GPU machine: drop the texture images no MetaWorld XML names.

    python experiments/gpu/trim_metaworld_wheel.py wheels/metaworld-3.1.1-py3-none-any.whl

The wheel is rewritten in place (36.7 -> 12.5 MB for 3.1.1: 21 of its 33 images are unused) with its RECORD
updated, so that wheels/, .gl and the first part of warp fit one 64 MiB call (experiments/gpu/setup.sh).  Only
files no scene can load are dropped: an image is kept when any XML in the wheel contains its file name.
"""

import os
import sys
import tempfile
import zipfile


def trim(path: str) -> list[str]:
    """Rewrite the wheel at `path` without unreferenced images; returns the dropped members."""
    with zipfile.ZipFile(path) as wheel:
        names = wheel.namelist()
        xml = "".join(wheel.read(n).decode() for n in names if n.endswith(".xml"))
        drop = {n for n in names if n.endswith((".png", ".jpeg", ".jpg")) and os.path.basename(n) not in xml}
        fd, tmp = tempfile.mkstemp(suffix=".whl", dir=os.path.dirname(os.path.abspath(path)))
        os.close(fd)
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as out:
            for name in names:
                if name in drop:
                    continue
                data = wheel.read(name)
                if name.endswith(".dist-info/RECORD"):
                    lines = data.decode().splitlines()
                    data = "".join(line + "\n" for line in lines if line.split(",")[0] not in drop).encode()
                out.writestr(name, data)
    os.replace(tmp, path)
    return sorted(drop)


if __name__ == "__main__":
    if len(sys.argv) != 2 or not sys.argv[1].endswith(".whl"):
        sys.exit("usage: python experiments/gpu/trim_metaworld_wheel.py PATH/metaworld-*.whl")
    dropped = trim(sys.argv[1])
    print(f"{sys.argv[1]}: dropped {len(dropped)} unreferenced images, now {os.path.getsize(sys.argv[1]) / 1e6:.1f} MB")
