"""Read PyTorch zip checkpoints (`torch.save` format since torch 1.6) into numpy, without torch.

A checkpoint is a zip archive with one top-level folder `<prefix>/` holding `data.pkl` (a pickle whose
tensors are `torch._utils._rebuild_tensor_v2(storage, offset, size, stride, ...)` calls and whose
storages are persistent ids `("storage", torch.FloatStorage, key, location, numel)`), the raw little-endian
bytes of each storage in `data/<key>`, and `byteorder`.  The unpickler below is restricted: it resolves
only the few globals a state dict needs and refuses every other one, so a checkpoint cannot run code.
"""

from __future__ import annotations

import collections
import pickle
import zipfile
from pathlib import Path
from typing import Any

import ml_dtypes
import numpy as np

# torch storage class name -> numpy dtype (little-endian).
STORAGE_DTYPES: dict[str, np.dtype] = {
    "DoubleStorage": np.dtype("<f8"),
    "FloatStorage": np.dtype("<f4"),
    "HalfStorage": np.dtype("<f2"),
    "BFloat16Storage": np.dtype(ml_dtypes.bfloat16),
    "LongStorage": np.dtype("<i8"),
    "IntStorage": np.dtype("<i4"),
    "ShortStorage": np.dtype("<i2"),
    "CharStorage": np.dtype("i1"),
    "ByteStorage": np.dtype("u1"),
    "BoolStorage": np.dtype("?"),
}


class _StorageType:
    """Stands in for a `torch.*Storage` class inside the pickle: only its dtype matters."""

    def __init__(self, name: str):
        self.name, self.dtype = name, STORAGE_DTYPES[name]


def _rebuild_tensor_v2(storage: np.ndarray, offset: int, size, stride, *_ignored) -> np.ndarray:
    """numpy twin of torch._utils._rebuild_tensor_v2: a strided view of the storage, copied."""
    size, stride = tuple(int(s) for s in size), tuple(int(s) for s in stride)
    if len(size) != len(stride):
        raise ValueError(f"torch checkpoint: tensor size {size} and stride {stride} differ in rank")
    last = offset + sum((n - 1) * s for n, s in zip(size, stride)) if all(size) else offset - 1
    if offset < 0 or last >= storage.size:
        raise ValueError(
            f"torch checkpoint: tensor (offset {offset}, size {size}, stride {stride}) runs past its "
            f"storage of {storage.size} elements"
        )
    if not all(size):
        return np.zeros(size, storage.dtype)
    item = storage.dtype.itemsize
    view = np.lib.stride_tricks.as_strided(
        storage[offset:], shape=size, strides=tuple(s * item for s in stride), writeable=False
    )
    return np.array(view, order="C")  # own, C-contiguous copy


def _rebuild_parameter(data: np.ndarray, *_ignored) -> np.ndarray:
    return data


_GLOBALS: dict[tuple[str, str], Any] = {
    ("collections", "OrderedDict"): collections.OrderedDict,
    ("torch._utils", "_rebuild_tensor_v2"): _rebuild_tensor_v2,
    ("torch._utils", "_rebuild_parameter"): _rebuild_parameter,
    **{("torch", name): _StorageType(name) for name in STORAGE_DTYPES},
}


class _RestrictedUnpickler(pickle.Unpickler):
    def __init__(self, file, archive: zipfile.ZipFile, prefix: str, byteorder: str):
        super().__init__(file)
        self.archive, self.prefix, self.byteorder = archive, prefix, byteorder
        self.storages: dict[str, np.ndarray] = {}

    def find_class(self, module: str, name: str) -> Any:
        try:
            return _GLOBALS[(module, name)]
        except KeyError:
            allowed = sorted(f"{m}.{n}" for m, n in _GLOBALS)
            raise pickle.UnpicklingError(
                f"torch checkpoint: refusing global {module}.{name}; a state-dict checkpoint may only use {allowed}"
            ) from None

    def persistent_load(self, pid: Any) -> np.ndarray:
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"):
            raise pickle.UnpicklingError(f"torch checkpoint: unknown persistent id {pid!r}; expected ('storage', ...)")
        _, storage_type, key, _location, numel = pid
        if not isinstance(storage_type, _StorageType):
            raise pickle.UnpicklingError(f"torch checkpoint: storage type {storage_type!r} is not a torch *Storage")
        key = str(key)
        if key not in self.storages:
            raw = self.archive.read(f"{self.prefix}data/{key}")
            array = np.frombuffer(raw, storage_type.dtype)
            if self.byteorder == "big" and storage_type.dtype.itemsize > 1:
                array = array.byteswap()
            if array.size < int(numel):
                raise ValueError(f"torch checkpoint: storage {key} holds {array.size} elements, expected {numel}")
            self.storages[key] = array
        return self.storages[key]


def load_torch_zip(path: str | Path) -> Any:
    """Unpickle a torch zip checkpoint; tensors come back as numpy arrays, containers as dicts."""
    path = Path(path)
    if not zipfile.is_zipfile(path):
        raise ValueError(
            f"{path}: not a PyTorch zip checkpoint (torch.save since 1.6 writes a zip archive); "
            "re-save it with torch.save(obj, path) from a recent torch"
        )
    with zipfile.ZipFile(path) as archive:
        pickles = [n for n in archive.namelist() if n.endswith("data.pkl") and n.count("/") == 1]
        if len(pickles) != 1:
            raise ValueError(f"{path}: expected exactly one '<prefix>/data.pkl' in the archive; found {pickles}")
        prefix = pickles[0][: -len("data.pkl")]
        names = set(archive.namelist())
        byteorder = archive.read(f"{prefix}byteorder").decode().strip() if f"{prefix}byteorder" in names else "little"
        if byteorder not in ("little", "big"):
            raise ValueError(f"{path}: byteorder {byteorder!r}; expected 'little' or 'big'")
        with archive.open(pickles[0]) as file:
            return _RestrictedUnpickler(file, archive, prefix, byteorder).load()


def find_state_dict(obj: Any, *, path: str = "checkpoint") -> dict[str, np.ndarray]:
    """The tensor dict in a loaded checkpoint: the object itself, or under 'state_dict'/'model'; strips 'module.'."""
    if isinstance(obj, dict):
        for key in ("state_dict", "model", "model_state_dict"):
            if key in obj and isinstance(obj[key], dict):
                return find_state_dict(obj[key], path=path)
        if obj and all(isinstance(v, np.ndarray) for v in obj.values()):
            prefix = "module."
            if all(k.startswith(prefix) for k in obj):
                return {k[len(prefix):]: v for k, v in obj.items()}
            return dict(obj)
    kind = type(obj).__name__
    keys = list(obj)[:8] if isinstance(obj, dict) else []
    raise ValueError(
        f"{path}: no state dict found (got a {kind} with keys {keys}); expected a dict of tensors, "
        "possibly nested under 'state_dict' or 'model'"
    )
