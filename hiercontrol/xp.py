"""Array namespace of the batched math: numpy on the C backend, torch on the device path.

The observation builder, the rewards, the joint laws' batched forms, the reference query and the
terrain lookups are written once against the array API (``array_api_compat``): numpy arrays in,
numpy out (the C backend, evaluation, deployment); torch tensors in, torch out on their device
(the MuJoCo Warp backend). Constants are moved to the caller's device and dtype once, by
:func:`const`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from array_api_compat import array_namespace, device, is_torch_array

__all__ = ["Array", "array_namespace", "const", "device", "is_torch_array", "namespace"]

#: A numpy array (the C backend) or a torch tensor (the device path): code typed with it is
#: written once against the array API and serves both.
Array = Any

_CONSTS: dict[tuple, Any] = {}


def namespace(*arrays: Any):
    """The array-API namespace of ``arrays``: ``numpy`` itself for numpy arrays (numpy 2 is
    array-API compliant; its compat wrappers cost microseconds on the 1 kHz path), else
    ``array_api_compat``'s (``array_api_compat.torch`` for torch tensors)."""
    if all(isinstance(a, (np.ndarray, np.generic, float, int)) for a in arrays):
        return np
    return array_namespace(*arrays)


def const(value: np.ndarray, like: Any, dtype: Any = None) -> Any:
    """``value`` as an array of ``like``'s kind and device; numpy for numpy. Float tables take
    ``like``'s dtype (or ``dtype``), integer and bool ones keep theirs.

    Device copies are cached by the identity of ``value``, so pass module-level or
    long-lived arrays (tables, index arrays), not temporaries.
    """
    if not is_torch_array(like):
        return value
    key = (id(value), str(device(like)), str(like.dtype if dtype is None else dtype))
    hit = _CONSTS.get(key)
    if hit is None or hit[0] is not value:
        import torch

        arr = torch.as_tensor(np.asarray(value), device=device(like))
        if dtype is not None:
            arr = arr.to(dtype)
        elif arr.is_floating_point():  # float tables take the caller's precision
            arr = arr.to(like.dtype)
        hit = (value, arr)
        _CONSTS[key] = hit
    return hit[1]
