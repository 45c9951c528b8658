"""numpy arrays and torch tensors in, the same kind out, without importing torch.

A base policy may emit numpy arrays or torch tensors (any float dtype, any
device). The correction is computed in float64 numpy; the result is written
into a *copy* of the input of the same type, dtype and device, so a wrapped
policy stays a drop-in replacement. Tensors are recognised by duck typing
(the module of their type is torch and they have detach/clone/new_tensor),
so this module never imports torch and runtime code stays torch-free.
"""
from __future__ import annotations

import numpy as np

from equitac_sdk.errors import ChunkError


def is_torch_tensor(x) -> bool:
    """True for a torch.Tensor (checked without importing torch)."""
    module = type(x).__module__ or ""
    return module.split(".")[0] == "torch" and all(hasattr(x, a) for a in ("detach", "clone", "new_tensor"))


def _dtype_name(x) -> str:
    return str(x.dtype)


def to_float64_numpy(actions, name: str = "actions") -> np.ndarray:
    """A float64 numpy view or copy of `actions` (never written to).

    actions: numpy array or torch tensor of a floating dtype, any shape.
    Raises ChunkError for integer / bool / object data (a pose needs floats).
    """
    if is_torch_tensor(actions):
        if not actions.is_floating_point():
            raise ChunkError(f"{name} tensor has dtype {_dtype_name(actions)}; expected a floating-point tensor")
        return actions.detach().cpu().double().numpy()
    if not isinstance(actions, np.ndarray):
        raise ChunkError(f"{name} is a {type(actions).__name__}; expected a numpy.ndarray or a torch.Tensor")
    if not np.issubdtype(actions.dtype, np.floating):
        raise ChunkError(f"{name} has dtype {actions.dtype}; expected a floating-point array")
    return np.asarray(actions, dtype=np.float64)


def replace_rows(actions, rows, dims: slice, values: np.ndarray, shape3):
    """New array/tensor like `actions` with [rows, :, dims] of its (B, m, D) view replaced.

    actions: the base policy's output (numpy or torch, never modified).
    rows: indices b into the leading axis of the (B, m, D) view `shape3`.
    values: (len(rows), m, dims width) float64, cast to the input's dtype.
    """
    if is_torch_tensor(actions):
        out = actions.detach().clone().contiguous()  # reshape below must be a view
        view = out.reshape(shape3)
        for k, b in enumerate(rows):
            view[b, :, dims] = actions.new_tensor(values[k])
        return out
    out = np.array(actions, copy=True, order="C")
    view = out.reshape(shape3)
    for k, b in enumerate(rows):
        view[b, :, dims] = values[k].astype(out.dtype)
    return out
