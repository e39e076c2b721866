"""Array views into the packed buffers of the compiled kernels, at no cost.

The fused kernels take their fixed data and scratch in a few flat buffers
(fewer arguments make a call from Python cheaper) and carve typed views out
of them (see :mod:`redundancy.kinematics.layout`, which says where).
``buf[s:e].reshape(shape)`` does that in numba, but runs a shape normalizer
and a C helper for every view, about 20 ns each: a noticeable part of a
control step that carves twenty of them. The intrinsics here build the
C-contiguous view directly.

They do not check bounds: callers carve only buffers laid out by the layout
spec, whose sizes are checked when the buffers are made.

The views are *borrowed*: they hold no reference to the buffer (no NRT
meminfo), so making and dropping one costs no reference counting. A kernel
that carved thirty views paid about 0.35 us a step for the atomic increments
and decrements that numba could not prune around its calls (0.87 -> 0.52 us
for the Panda's control step). A borrowed view is valid while its buffer is:
the buffers are the kernel's arguments, alive for the whole call, so the views
are for use inside compiled code and are never returned to Python (Python
code takes its views with :meth:`redundancy.kinematics.layout.Layout.view`).

With ``NUMBA_DISABLE_JIT=1`` (numba's pure-Python mode, for a debugger or
coverage) the same names are plain NumPy functions that give the same views.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba.core import config

__all__ = ["view", "view2", "view2_readonly", "view3", "view3_readonly", "view_readonly"]


def _view_py(buf: np.ndarray, offset: int, shape: tuple[int, ...]) -> np.ndarray:
    return buf[offset : offset + math.prod(shape)].reshape(shape)


def _view_readonly_py(buf: np.ndarray, offset: int, shape: tuple[int, ...]) -> np.ndarray:
    out = _view_py(buf, offset, shape).view()
    out.flags.writeable = False
    return out


def borrowed_view(context: Any, builder: Any, buf_t: Any, buf: Any, off: Any, dims: Any,
                  view_t: Any) -> Any:  # fmt: skip
    """LLVM of the C-ordered view ``view_t`` of ``buf[off : off + prod(dims)]`` (numba
    lowering; ``off`` and ``dims`` are intp values): no meminfo, no reference counting."""
    from numba import types
    from numba.np.arrayobj import make_array, populate_array

    src = make_array(buf_t)(context, builder, buf)
    intp = context.get_value_type(types.intp)
    itemsize = context.get_abi_sizeof(context.get_data_type(buf_t.dtype))
    ndim = len(dims)
    strides = [intp(0)] * ndim
    step = intp(itemsize)
    for k in range(ndim - 1, -1, -1):
        strides[k] = step
        step = builder.mul(step, dims[k])
    out = make_array(view_t)(context, builder)
    populate_array(
        out,
        data=builder.gep(src.data, [off]),
        shape=list(dims),
        strides=strides,
        itemsize=intp(itemsize),
        meminfo=None,
        parent=None,
    )
    return out._getvalue()


def _view_intrinsic(readonly: bool) -> Any:
    from numba import types
    from numba.extending import intrinsic

    def typer(typingctx: Any, buf: Any, offset: Any, shape: Any) -> Any:
        if not (isinstance(buf, types.Array) and buf.ndim == 1 and buf.layout == "C"):
            return None
        if not (isinstance(offset, types.Integer) and isinstance(shape, types.UniTuple)):
            return None
        if not isinstance(shape.dtype, types.Integer):
            return None
        ndim = shape.count
        view_type = types.Array(buf.dtype, ndim, "C", readonly=readonly or not buf.mutable)

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            buf_t, off_t, shape_t = sig.args
            off = context.cast(builder, args[1], off_t, types.intp)
            dims = [
                context.cast(builder, builder.extract_value(args[2], k), shape_t.dtype, types.intp)
                for k in range(ndim)
            ]
            return borrowed_view(context, builder, buf_t, args[0], off, dims, sig.return_type)

        return view_type(buf, offset, shape), codegen

    typer.__name__ = "view_readonly" if readonly else "view"
    return intrinsic(typer)


if config.DISABLE_JIT:  # type: ignore[attr-defined]
    view: Any = _view_py
    view_readonly: Any = _view_readonly_py
else:
    #: ``view(buf, offset, shape)``: the C-ordered view of ``buf[offset : offset + prod(shape)]``
    #: with ``len(shape)`` dimensions.
    view = _view_intrinsic(readonly=False)
    #: The same view typed read-only: for the chain's data, so that a kernel called on them
    #: has the signature it has on the (read-only) arrays of a :class:`Chain` and is compiled once.
    view_readonly = _view_intrinsic(readonly=True)

# the names by dimension, as older callers spell them
view2 = view3 = view
view2_readonly = view3_readonly = view_readonly
