"""Array views into the packed buffers of the compiled kernels, at no cost.

The fused kernels take their fixed data and scratch in a few flat float64
buffers (fewer arguments make a call from Python cheaper) and carve typed
views out of them. ``buf[s:e].reshape(shape)`` does that in numba, but runs a
shape normalizer and a C helper for every view, about 20 ns each: a
noticeable part of a 2.5 us control step that carves twenty of them. These
intrinsics build the C-contiguous view directly.

They do not check bounds: callers carve only buffers laid out by the
``pack_*`` functions, whose sizes are checked when the buffers are made.
"""

from __future__ import annotations

from typing import Any

from numba import types
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

__all__ = ["view2", "view2_readonly", "view3", "view3_readonly"]


def _view_intrinsic(ndim: int, readonly: bool = False) -> Any:
    def typer(typingctx: Any, buf: Any, offset: Any, shape: Any) -> Any:
        if not (isinstance(buf, types.Array) and buf.ndim == 1 and buf.layout == "C"):
            return None
        if not (isinstance(offset, types.Integer) and isinstance(shape, types.UniTuple)):
            return None
        if shape.count != ndim or not isinstance(shape.dtype, types.Integer):
            return None
        view_type = types.Array(buf.dtype, ndim, "C", readonly=readonly or not buf.mutable)

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            buf_t, off_t, shape_t = sig.args
            src = make_array(buf_t)(context, builder, args[0])
            intp = context.get_value_type(types.intp)
            off = context.cast(builder, args[1], off_t, types.intp)
            dims = [
                context.cast(builder, builder.extract_value(args[2], k), shape_t.dtype, types.intp)
                for k in range(ndim)
            ]
            itemsize = context.get_abi_sizeof(context.get_data_type(buf_t.dtype))
            strides = [intp(0)] * ndim
            step = intp(itemsize)
            for k in range(ndim - 1, -1, -1):
                strides[k] = step
                step = builder.mul(step, dims[k])
            out = make_array(sig.return_type)(context, builder)
            populate_array(
                out,
                data=builder.gep(src.data, [off]),
                shape=dims,
                strides=strides,
                itemsize=intp(itemsize),
                meminfo=src.meminfo,
                parent=None,
            )
            value = out._getvalue()
            # the view keeps the buffer alive like any numba view
            context.nrt.incref(builder, sig.return_type, value)
            return value

        return view_type(buf, offset, shape), codegen

    typer.__name__ = f"view{ndim}" + ("_readonly" if readonly else "")
    return intrinsic(typer)


#: ``view2(buf, offset, (rows, cols))``: the C-ordered 2-D view of
#: ``buf[offset : offset + rows * cols]``.
view2 = _view_intrinsic(2)
#: ``view3(buf, offset, (a, b, c))``: the C-ordered 3-D view of
#: ``buf[offset : offset + a * b * c]``.
view3 = _view_intrinsic(3)
#: The same views typed read-only: for the chain's data, so that a kernel called on them
#: has the signature it has on the (read-only) arrays of a :class:`Chain` and is compiled once.
view2_readonly = _view_intrinsic(2, readonly=True)
view3_readonly = _view_intrinsic(3, readonly=True)
