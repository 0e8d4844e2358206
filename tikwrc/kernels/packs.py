"""Taichi: a kernel's argument packs, built from its layout's ``ARGUMENTS`` (role → array name
→ (dtype, ndim)): one ``ti.types.argpack`` of ndarrays per role, the packs filled from arrays by
name, and every array of the packs by name for the kernel functions' namespace ``S``. The 2D
kernel (:mod:`tikwrc.kernels.advance`) and the 3D one (:mod:`tikwrc.kernels.frame3d`) share
them.

Every array travels flat (1-D), its shape in the ``dims`` table (one row of :data:`MAX_RANK`
extents per array, in the layout's order) appended to the layout's integer parameters (a kernel
may take 64 argument slots, pack members included, and the 2D kernel used all 64), and the
kernel functions index it in that shape through a :class:`FlatArray`,
whose strides are locals of the kernel's parallel loop. Taichi 1.7's CPU code reloads an
ndarray's shape from the kernel's arguments at every access of a many-dimensional ndarray
(a store might alias them) and cannot hoist the index arithmetic out of a loop; with the
strides in registers each access is the base address and one offset. Measured on the band
product of the flagship's 9,014 rows: 70 → 31 µs.

Kernels write ``a[i] = a[i] + v``, not ``a[i] += v``: Taichi makes an augmented assignment to
an array an atomic operation, demoted to a plain one only where it can prove the index the
parallel loop's own, which a flat index is not (the flagship's last update of v: 75 → 33 µs).
"""

from typing import Any

import numpy as np
import taichi as ti
from taichi.lang import impl

#: the layouts' dtype names as Taichi's
DTYPES = {"f64": ti.f64, "i32": ti.i32}
#: the most dimensions an array of a layout has (the ``dims`` table's columns)
MAX_RANK = 4

Arguments = dict[str, dict[str, tuple[str, int]]]


def pack_types(arguments: Arguments) -> dict:
    """One argument pack type per role of ``arguments``, its members by name, each a flat
    ndarray."""
    return {role: ti.types.argpack(**{name: ti.types.ndarray(dtype=DTYPES[dtype], ndim=1)
                                      for name, (dtype, _) in members.items()})
            for role, members in arguments.items()}


def _ranks(arguments: Arguments) -> list[tuple[str, int]]:
    """Every array's name and rank in the layout's order: the rows of the ``dims`` table."""
    return [(name, rank) for members in arguments.values() for name, (_, rank) in members.items()]


def array_dims(arguments: Arguments, shapes: dict[str, tuple[int, ...]]) -> np.ndarray:
    """The ``dims`` table of arrays of ``shapes`` (name → shape, each of its layout's rank)."""
    ranks = _ranks(arguments)
    dims = np.ones((len(ranks), MAX_RANK), dtype=np.int32)
    for row, (name, _) in enumerate(ranks):
        dims[row, :len(shapes[name])] = shapes[name]
    return dims


def fill_packs(types: dict, arguments: Arguments, arrays: dict) -> dict:
    """The argument packs (role → pack) of ``types`` from the flat arrays by name (numpy views
    on the CPU, device ndarrays elsewhere)."""
    return {role: types[role](**{name: arrays[name] for name in members}) for role, members in arguments.items()}


#: an array's extents known when the kernel is compiled (None: read at run time), by axis
Extents = tuple[int | None, ...]


class FlatArray:
    """A flat ndarray indexed in its shape: ``A[i, j, k]`` is ``A[(i d1 + j) d2 + k]``, the
    strides read from the ``dims`` table (at ``dims[start + MAX_RANK row + axis]``) into locals
    once, where the namespace is built. Where the extents after an axis are all known when the
    kernel is compiled (``static``), that axis's stride is a constant: the compiler folds it into
    the address (an element's row of a table of 4 columns, ``4 i + k``), which saves the
    multiplications and the registers that hold the strides in the kernels' loops."""

    def __init__(self, array, dims, start: int, rank: int, static: Extents | None = None):
        self.array = array
        self.rank = rank
        self._dims = dims
        self._start = start
        strides = []
        stride: Any = 1  # an int while the extents are known, then a Taichi expression
        for axis in range(rank - 1, 0, -1):  # the stride of axis k − 1 is d_k … d_{rank−1}
            known = None if static is None else static[axis]
            extent = known if known is not None else impl.subscript(None, dims, start + axis)
            if isinstance(stride, int) and isinstance(extent, int):
                stride = stride * extent
            else:
                stride = impl.expr_init(extent if isinstance(stride, int) and stride == 1 else stride * extent)
            strides.append(stride)
        self.strides = tuple(reversed(strides))

    @property
    def shape(self) -> tuple:
        """The array's shape (its ``dims`` row, read where asked)."""
        return tuple(impl.subscript(None, self._dims, self._start + axis) for axis in range(self.rank))

    def __getitem__(self, index):
        index = index if isinstance(index, tuple) else (index,)
        if len(index) != self.rank:
            raise IndexError(f"{len(index)} indices into an array of rank {self.rank}")
        flat = index[-1]
        for axis in range(self.rank - 1):
            flat = flat + index[axis] * self.strides[axis]
        return impl.subscript(None, self.array, flat)


def pack_members(packs, arguments: Arguments, shapes: tuple[str, int],
                 static: dict[str, Extents] | None = None) -> dict:
    """Every array of the kernel's ``packs`` (its pack arguments, in the roles' order) by name
    as a :class:`FlatArray`; ``shapes``: the integer array holding ``dims`` and where it starts
    (:func:`with_dims`); ``static``: the extents of some arrays known at compile time (which
    :func:`check_extents` holds the arrays to). Called at compile time inside the kernel's
    parallel loop (in ``ti.static``), so that the strides are that loop's locals: a local of the
    kernel's outer scope would reach the loop as a global temporary, read from memory at every
    use."""
    raw = {name: getattr(pack, name) for pack, role in zip(packs, arguments) for name in arguments[role]}
    table, start = shapes
    static = static or {}
    return {name: FlatArray(raw[name], raw[table], start + MAX_RANK * row, rank, static.get(name))
            for row, (name, rank) in enumerate(_ranks(arguments))}


def check_extents(arrays: dict[str, np.ndarray], static: dict[str, Extents]) -> None:
    """Raise ValueError where an array's shape is not the one a kernel variant is compiled for
    (a packing that disagrees with the layout: indexed in the wrong shape, it would be read
    wrong, silently)."""
    for name, extents in static.items():
        shape = arrays[name].shape
        if len(shape) != len(extents) or any(e is not None and e != d for e, d in zip(extents, shape)):
            raise ValueError(f"kernel array {name}: shape {shape}, the kernel is compiled for {extents} "
                             f"(None: any)")


def with_dims(arguments: Arguments, arrays: dict[str, np.ndarray], shapes: tuple[str, int]) -> np.ndarray:
    """The integer array ``shapes[0]`` of ``arrays`` (``shapes[1]`` entries long) with the
    ``dims`` table of all of ``arrays`` appended."""
    table, start = shapes
    if arrays[table].shape != (start,):
        raise ValueError(f"{table}: {arrays[table].shape[0]} entries, the layout's {start} expected")
    dims = array_dims(arguments, {name: array.shape for name, array in arrays.items()})
    return np.concatenate([arrays[table], dims.reshape(-1)]).astype(np.int32)


def dims_entry(arguments: Arguments, shapes: tuple[str, int], name: str, axis: int) -> int:
    """Where in ``shapes[0]`` array ``name``'s extent along ``axis`` is."""
    row = [n for n, _ in _ranks(arguments)].index(name)
    return shapes[1] + MAX_RANK * row + axis


__all__ = ["DTYPES", "Extents", "FlatArray", "MAX_RANK", "array_dims", "check_extents", "dims_entry", "fill_packs",
           "pack_members", "pack_types", "with_dims"]
