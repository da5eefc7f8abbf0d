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
        stack=lambda xs, axis=0: np.stack(xs, axis=axis),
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


def namespace(*arrays) -> SimpleNamespace:
    """The array namespace of the given arrays: torch if any is a tensor, else numpy."""
    global _TORCH
    if any(_is_torch(a) for a in arrays):
        if _TORCH is None:
            import sys

            _TORCH = _torch_namespace(sys.modules["torch"])
        return _TORCH
    return _NUMPY
