"""The one layout spec of the packed kernel buffers.

A call from Python into numba costs about 0.1 us per array argument, so the
compiled kernels take their fixed data and scratch in a few flat buffers.
Every such buffer is declared here once, as an ordered list of named fields
with shapes written in the chain's size ``n`` (joints) and the task's size
``m`` (rows). From that declaration come

* the offsets and sizes (``Layout.size``, ``Field.offset``, ``Field.slice``);
* the compiled kernels' views: ``carve(buf, FIELD, n, m)`` inside numba code,
  where ``FIELD`` is a field's ``key`` bound to a module-level name, gives the
  C-contiguous view (or, for a field of shape ``()``, the scalar) at no cost
  (a borrowed view, valid during the kernel's call: see :mod:`.views`);
* the Python side's views and packers (``Layout.view``, ``Layout.pack``).

Nobody outside a layout declaration spells an offset. The declarations: this
module (the chain's buffers), :mod:`redundancy.control.buffers` (the laws' buffers and
gains), :mod:`redundancy.tasks.layout` (the IK step's), :mod:`redundancy.physics.kernels`
(the plant's), :mod:`redundancy.dynamics.kernels` (the spatial-inertia record),
:mod:`redundancy.dynamics.blocked` (the batch M(q) kernel's packed rows and work rows),
:mod:`redundancy.kinematics.tree_kernels` (the tree CRBA's composite) and
:mod:`redundancy.geometry.kernels` (the capsule row); each kernel reads the constants
its declaration generates (``tests/test_layout_records.py`` scans the kernels for a
spelled number). Layouts that begin with another
one (the control step's scratch begins with the w scratch, the control plan's
buffers with the chain's) are declared with :meth:`Layout.extend`, so a
kernel that takes the shorter layout accepts the longer buffer.

Note: numba caches a compiled kernel against its own source file only. After
an edit of this spec, clear the ``__pycache__`` ``*.nbi``/``*.nbc`` files of
the kernel modules (a fresh install or CI always starts clean).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numba as nb
import numpy as np
import numpy.typing as npt
from numba.core import types as nbt
from numba.extending import lower_builtin, type_callable

from ..errors import InputError
from .views import borrowed_view

__all__ = [
    "CHAIN_FLOATS",
    "CHAIN_INTS",
    "W_SCRATCH",
    "Field",
    "Layout",
    "Size",
    "at",
    "carve",
    "carve_readonly",
    "m",
    "n",
]

# ---------------------------------------------------------------------------
# sizes: polynomials of degree <= 2 in n and m

_MONOMIALS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))  # powers of (n, m)
_DEGREE = 2


@dataclass(frozen=True)
class Size:
    """A size written in n and m: sum of ``coeffs[k] * n^a m^b`` over ``_MONOMIALS``."""

    coeffs: tuple[int, int, int, int, int, int]

    @staticmethod
    def of(x: SizeLike) -> Size:
        if isinstance(x, Size):
            return x
        if isinstance(x, int | np.integer) and not isinstance(x, bool):
            return Size((int(x), 0, 0, 0, 0, 0))
        raise TypeError(f"a layout size is an int or an expression in n and m, got {x!r}")

    def __add__(self, other: SizeLike) -> Size:
        o = Size.of(other)
        return Size(tuple(a + b for a, b in zip(self.coeffs, o.coeffs, strict=True)))  # type: ignore[arg-type]

    __radd__ = __add__

    def __mul__(self, other: SizeLike) -> Size:
        o = Size.of(other)
        out = [0] * len(_MONOMIALS)
        for i, (a1, b1) in enumerate(_MONOMIALS):
            for j, (a2, b2) in enumerate(_MONOMIALS):
                c = self.coeffs[i] * o.coeffs[j]
                if c == 0:
                    continue
                powers = (a1 + a2, b1 + b2)
                if sum(powers) > _DEGREE:
                    raise ValueError("layout sizes are limited to degree 2 in n and m")
                out[_MONOMIALS.index(powers)] += c
        return Size(tuple(out))  # type: ignore[arg-type]

    __rmul__ = __mul__

    def __call__(self, n: int, m: int) -> int:
        """The size for n joints and m task rows (as :func:`at`, in the order of _MONOMIALS)."""
        c = self.coeffs
        return int(c[0] + c[1] * n + c[2] * m + c[3] * n * n + c[4] * n * m + c[5] * m * m)

    def __str__(self) -> str:
        names = ("", "n", "m", "n^2", "n m", "m^2")
        terms = []
        for c, s in zip(self.coeffs, names, strict=True):
            if c:
                terms.append(str(c) if not s else s if c == 1 else f"{c} {s}")
        return " + ".join(terms) or "0"


SizeLike = Size | int

#: the symbols the shapes are written in
n = Size((0, 1, 0, 0, 0, 0))
m = Size((0, 0, 1, 0, 0, 0))


def _product(dims: tuple[Size, ...]) -> Size:
    out = Size.of(1)
    for d in dims:
        out = out * d
    return out


@dataclass(frozen=True)
class Field:
    """One named array (or scalar, shape ``()``) inside a packed buffer."""

    name: str
    shape: tuple[Size, ...]
    offset: Size
    readonly: bool = False

    @cached_property
    def size(self) -> Size:
        return _product(self.shape)

    @property
    def key(self) -> tuple[tuple[int, ...], tuple[tuple[int, ...], ...]]:
        """The field as the compiled side takes it: (offset coefficients, shape coefficients)."""
        return self.offset.coeffs, tuple(d.coeffs for d in self.shape)

    def shape_at(self, n: int, m: int) -> tuple[int, ...]:
        return tuple(d(n, m) for d in self.shape)

    def slice(self, n: int, m: int) -> slice:
        """Where the field sits in its buffer, for n joints and m task rows."""
        o = self.offset(n, m)
        return slice(o, o + self.size(n, m))

    def index(self, n: int = 0, m: int = 0) -> int:
        """The position of a scalar field."""
        if self.shape:
            raise InputError(f"field {self.name!r} has shape {self.shape_at(n, m)}, not a scalar")
        return self.offset(n, m)


@dataclass(frozen=True)
class Layout:
    """An ordered list of fields packed one after the other into a flat buffer."""

    name: str
    dtype: type
    fields: tuple[Field, ...]

    @staticmethod
    def of(
        name: str,
        dtype: type,
        spec: Mapping[str, tuple[SizeLike, ...]],
        *,
        readonly: tuple[str, ...] = (),
    ) -> Layout:
        """A layout from ``{field name: shape}`` in order; fields named in ``readonly`` are
        carved read-only (the chain's data: one compiled signature with a :class:`Chain`'s)."""
        return Layout(name, dtype, ()).extend(name, spec, readonly=readonly)

    def extend(
        self, name: str, spec: Mapping[str, tuple[SizeLike, ...]], *, readonly: tuple[str, ...] = ()
    ) -> Layout:
        """This layout followed by the fields of ``spec``."""
        fields = list(self.fields)
        o = self.total
        for fname, shape in spec.items():
            if any(f.name == fname for f in fields):
                raise ValueError(f"layout {name!r}: field {fname!r} declared twice")
            dims = tuple(Size.of(d) for d in shape)
            fields.append(Field(fname, dims, o, fname in readonly))
            o = o + _product(dims)
        return Layout(name, self.dtype, tuple(fields))

    @cached_property
    def total(self) -> Size:
        """The buffer's length as an expression in n and m (computed once: a layout is
        immutable, and packers ask for it at every buffer they make)."""
        out = Size.of(0)
        for f in self.fields:
            out = out + f.size
        return out

    def size(self, n: int, m: int) -> int:
        return self.total(n, m)

    @cached_property
    def _by_name(self) -> dict[str, Field]:
        return {f.name: f for f in self.fields}

    def __getitem__(self, name: str) -> Field:
        f = self._by_name.get(name)
        if f is None:
            raise KeyError(f"layout {self.name!r} has no field {name!r}")
        return f

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)

    def field(self, name: str) -> Field:
        """The field ``name``; InputError (listing the fields) for an unknown one."""
        try:
            return self[name]
        except KeyError:
            raise InputError(
                f"layout {self.name!r} has no field {name!r}; fields: {', '.join(self.names)}"
            ) from None

    def view(self, buf: np.ndarray, name: str, n: int, m: int) -> Any:
        """The field ``name`` of ``buf`` as a writeable view (a field of shape () gives a
        (1,) view, so that it can be written in place). InputError for an unknown field."""
        f = self.field(name)
        part = buf[f.slice(n, m)]
        return part.reshape(f.shape_at(n, m)) if f.shape else part

    def views(self, buf: np.ndarray, n: int, m: int) -> dict[str, Any]:
        return {f.name: self.view(buf, f.name, n, m) for f in self.fields}

    def pack(self, n: int, m: int, /, **values: npt.ArrayLike) -> np.ndarray:
        """A new buffer with each named field set (the others zero).

        Raises InputError for an unknown field or a value of the wrong shape.
        """
        size, placed = self._placed(n, m)
        buf: np.ndarray = np.zeros(size, dtype=self.dtype)
        for key, value in values.items():
            where = placed.get(key)
            if where is None:
                self.field(key)  # raises, listing the fields
            sl, want = where  # type: ignore[misc]
            a = np.asarray(value)
            if a.shape != want and not (want == () and a.size == 1):
                raise InputError(f"{self.name} field {key!r}: shape {a.shape}, expected {want}")
            buf[sl] = a.ravel()
        return buf

    @cached_property
    def _placements(
        self,
    ) -> dict[tuple[int, int], tuple[int, dict[str, tuple[slice, tuple[int, ...]]]]]:
        return {}

    def _placed(self, n: int, m: int) -> tuple[int, dict[str, tuple[slice, tuple[int, ...]]]]:
        """The buffer's length and each field's (slice, shape) for n and m, computed once
        per size (builders pack many small buffers)."""
        hit = self._placements.get((n, m))
        if hit is None:
            hit = (self.total(n, m),
                   {f.name: (f.slice(n, m), f.shape_at(n, m)) for f in self.fields})  # fmt: skip
            self._placements[(n, m)] = hit
        return hit

    def describe(self) -> str:
        """One line per field: name, shape and offset in n and m."""
        lines = [f"{self.name} ({np.dtype(self.dtype).name}, length {self.total}):"]
        for f in self.fields:
            shape = ", ".join(str(d) for d in f.shape)
            lines.append(f"  {f.name:<12} ({shape}) at {f.offset}")
        return "\n".join(lines)


# ---------------------------------------------------------------------------
# the compiled side


@nb.njit(cache=True, nogil=True, inline="always", fastmath=False)
def at(c, n, m):  # type: ignore[no-untyped-def]
    """A :class:`Size`'s value from its coefficients ``c`` (numba and Python)."""
    return c[0] + c[1] * n + c[2] * m + c[3] * n * n + c[4] * n * m + c[5] * m * m


def _carve_py(buf: np.ndarray, key: Any, n: int, m: int, readonly: bool) -> Any:
    o = at(key[0], n, m)
    shape = tuple(at(d, n, m) for d in key[1])
    if not shape:
        return buf[o]
    out = buf[o : o + math.prod(shape)].reshape(shape)
    if readonly:
        out = out.view()
        out.flags.writeable = False
    return out


def carve(buf: np.ndarray, key: Any, n: int, m: int) -> Any:
    """The field ``key`` (a :attr:`Field.key`) of ``buf``: a C-contiguous view, or the
    value of a scalar field. In compiled code the view costs nothing (it is borrowed: it
    holds no reference to ``buf`` and must not outlive the call); no bounds check
    (buffers are made by :meth:`Layout.pack` or at :meth:`Layout.size`)."""
    return _carve_py(buf, key, n, m, False)


def carve_readonly(buf: np.ndarray, key: Any, n: int, m: int) -> Any:
    """:func:`carve` typed read-only."""
    return _carve_py(buf, key, n, m, True)


def _carve_type(buf: Any, key: Any, n: Any, m: Any, readonly: bool) -> Any:
    """The numba type of ``carve(buf, key, n, m)``, or None where it does not apply."""
    k: Any = key  # numba's type objects carry no type hints of use here
    if not (isinstance(buf, nbt.Array) and buf.ndim == 1 and buf.layout == "C"):
        return None
    if not (isinstance(key, nbt.BaseTuple) and len(k) == 2):
        return None
    if not (isinstance(n, nbt.Integer) and isinstance(m, nbt.Integer)):
        return None
    ndim = len(k[1])
    if ndim == 0:
        return buf.dtype
    return nbt.Array(buf.dtype, ndim, "C", readonly=readonly or not buf.mutable)


def _carve_lower(context: Any, builder: Any, sig: Any, args: Any) -> Any:
    """LLVM of a carve, in place: the offset and shape polynomials, then the value or the
    borrowed view (:func:`.views.borrowed_view`)."""
    from numba.np.arrayobj import make_array

    buf_t, key_t, n_t, m_t = sig.args
    nv = context.cast(builder, args[2], n_t, nbt.intp)
    mv = context.cast(builder, args[3], m_t, nbt.intp)

    def size(coeffs: Any, coeffs_t: Any) -> Any:  # sum c_k n^a m^b, as Size.__call__
        total = context.get_constant(nbt.intp, 0)
        for j, (a, b) in enumerate(_MONOMIALS):
            c = context.cast(builder, builder.extract_value(coeffs, j), coeffs_t[j], nbt.intp)
            for _ in range(a):
                c = builder.mul(c, nv)
            for _ in range(b):
                c = builder.mul(c, mv)
            total = builder.add(total, c)
        return total

    off = size(builder.extract_value(args[1], 0), key_t[0])
    shape_v, shape_t = builder.extract_value(args[1], 1), key_t[1]
    dims = [size(builder.extract_value(shape_v, d), shape_t[d]) for d in range(len(shape_t))]
    if not dims:
        data = make_array(buf_t)(context, builder, args[0]).data  # type: ignore[no-untyped-call]
        return builder.load(builder.gep(data, [off]))
    return borrowed_view(context, builder, buf_t, args[0], off, dims, sig.return_type)


def _register_carve(fn: Any, readonly: bool) -> None:
    """Make the Python function ``fn`` compile in place in numba code: typed by
    :func:`_carve_type`, lowered by :func:`_carve_lower`. (An ``@overload`` compiled an
    implementation function for every signature: about 1.7 s of a cold start.)"""

    @type_callable(fn)
    def _typing(context):  # type: ignore[no-untyped-def]
        def typer(buf, key, n, m):  # type: ignore[no-untyped-def]
            return _carve_type(buf, key, n, m, readonly)

        return typer

    lower_builtin(fn, nbt.Any, nbt.Any, nbt.Any, nbt.Any)(_carve_lower)  # type: ignore[no-untyped-call]


_register_carve(carve, readonly=False)
_register_carve(carve_readonly, readonly=True)


# ---------------------------------------------------------------------------
# the buffers

#: the chain's floats (kinematics.kernels.w_gradient_flat)
CHAIN_FLOATS = Layout.of(
    "chain floats",
    np.float64,
    {"parents": (n + 1, 4, 4), "axes": (n, 3)},
    readonly=("parents", "axes"),
)
#: the chain's integers: sizes, joint types, task rows
CHAIN_INTS = Layout.of("chain ints", np.int64, {"n": (), "m": (), "types": (n,), "rows": (m,)})
#: scratch of w and dw/dq (kinematics.kernels.w_scratch)
W_SCRATCH = Layout.of(
    "w scratch",
    np.float64,
    {
        "frames": (n + 1, 4, 4),
        "J": (6, n),
        "G": (m, m),
        "L": (m, m),
        "X": (m, n),
        "Y": (6, n),
    },
)

# The control layouts (the plan's floats and ints, the step's scratch and state, the laws'
# vectors and gains) are declared in redundancy.control.buffers, with the laws, and read
# from there. Their old names here are kept as a lazy forward to those same objects (public
# names are contracts; redundancy.control imports this module, so the forward is lazy).
_CONTROL_LAYOUTS = (
    "INFO", "PLAN_FLOATS", "PLAN_INTS", "STEP_SCRATCH", "STEP_STATE", "LAW", "BOX_QP_LAW",
    "POSTURE_QP_LAW",
)  # fmt: skip


def __getattr__(name: str) -> Any:
    if name in _CONTROL_LAYOUTS or name == "LAYOUTS":
        from ..control import buffers

        if name == "LAYOUTS":
            return (CHAIN_FLOATS, CHAIN_INTS, W_SCRATCH, *buffers.LAYOUTS)
        return getattr(buffers, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
