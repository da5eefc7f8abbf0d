"""The few array operations the physics needs, for numpy and torch alike.

The physics is written once against this namespace so the runtime (numpy, inside
Blender) and training (torch, with gradients) run the same equations. torch is
never imported here: a tensor is recognised by its type's module name.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..numerics import arcsin, arctan2, cos, exp, sin


def _is_torch(x) -> bool:
    return type(x).__module__.startswith("torch")


def _stack(xs, axis=0):
    """``np.stack`` of equal-shape arrays, the same values and dtype (C-contiguous): one
    output array filled in place (``np.stack`` expands every input and concatenates them,
    which costs twice the time for the physics' arrays of a few people)."""
    arrays = [np.asarray(x) for x in xs]
    shape = arrays[0].shape
    at = axis + len(shape) + 1 if axis < 0 else axis
    if not 0 <= at <= len(shape):
        raise ValueError(f"stack: axis {axis} is out of bounds for {len(shape) + 1} dimensions")
    out = np.empty((*shape[:at], len(arrays), *shape[at:]), dtype=np.result_type(*arrays))
    lead = (Ellipsis,) if at == len(shape) else (slice(None),) * at
    for k, a in enumerate(arrays):
        if a.shape != shape:
            raise ValueError(f"stack: all arrays must have one shape, got {shape} and {a.shape}")
        out[(*lead, k)] = a
    return out


def _numpy_namespace() -> SimpleNamespace:
    return SimpleNamespace(
        name="numpy",
        sin=sin,
        cos=cos,
        sqrt=np.sqrt,  # correctly rounded (IEEE 754): deterministic as it is
        exp=exp,
        arcsin=arcsin,
        arctan2=arctan2,
        abs=np.abs,
        sign=np.sign,
        where=np.where,
        clip=np.clip,
        stack=_stack,
        concat=lambda xs, axis=0: np.concatenate(xs, axis=axis),
        zeros_like=np.zeros_like,
        ones_like=np.ones_like,
        solve=lambda a, b: np.linalg.solve(a, b[..., None])[..., 0],
        sum=lambda x, axis=None: np.sum(x, axis=axis),
        asarray=lambda x, like: np.asarray(x, dtype=like.dtype),
    )


def _torch_namespace(torch) -> SimpleNamespace:
    return SimpleNamespace(
        name="torch",
        sin=torch.sin,
        cos=torch.cos,
        sqrt=torch.sqrt,
        exp=torch.exp,
        arcsin=torch.asin,
        arctan2=torch.atan2,
        abs=torch.abs,
        sign=torch.sign,
        where=torch.where,
        clip=torch.clamp,
        stack=lambda xs, axis=0: torch.stack(xs, dim=axis),
        concat=lambda xs, axis=0: torch.cat(xs, dim=axis),
        zeros_like=torch.zeros_like,
        ones_like=torch.ones_like,
        solve=lambda a, b: torch.linalg.solve(a, b.unsqueeze(-1)).squeeze(-1),
        sum=lambda x, axis=None: torch.sum(x) if axis is None else torch.sum(x, dim=axis),
        asarray=lambda x, like: torch.as_tensor(x, dtype=like.dtype, device=like.device),
    )


_NUMPY = _numpy_namespace()
_TORCH = None


#: Types that are never tensors (checked first: the runtime asks for every small operation).
_PLAIN = frozenset({np.ndarray, np.float64, float, int, bool})


def namespace(*arrays) -> SimpleNamespace:
    """The array namespace of the given arrays: torch if any is a tensor, else numpy."""
    global _TORCH
    for a in arrays:
        if type(a) not in _PLAIN and _is_torch(a):
            if _TORCH is None:
                import sys

                _TORCH = _torch_namespace(sys.modules["torch"])
            return _TORCH
    return _NUMPY
