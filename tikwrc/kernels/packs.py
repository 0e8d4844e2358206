"""Taichi: a kernel's argument packs, built from its layout's ``ARGUMENTS`` (role → array name
→ (dtype, ndim)): one ``ti.types.argpack`` of ndarrays per role, the packs filled from arrays by
name, and every array of the packs by name for the kernel functions' namespace ``S``. The 2D
kernel (:mod:`tikwrc.kernels.advance`) and the 3D one (:mod:`tikwrc.kernels.frame3d`) share
them."""

import taichi as ti

#: the layouts' dtype names as Taichi's
DTYPES = {"f64": ti.f64, "i32": ti.i32}

Arguments = dict[str, dict[str, tuple[str, int]]]


def pack_types(arguments: Arguments) -> dict:
    """One argument pack type per role of ``arguments``, its members by name."""
    return {role: ti.types.argpack(**{name: ti.types.ndarray(dtype=DTYPES[dtype], ndim=ndim)
                                      for name, (dtype, ndim) in members.items()})
            for role, members in arguments.items()}


def fill_packs(types: dict, arguments: Arguments, arrays: dict) -> dict:
    """The argument packs (role → pack) of ``types`` from the arrays by name (numpy arrays on the
    CPU, device ndarrays elsewhere)."""
    return {role: types[role](**{name: arrays[name] for name in members}) for role, members in arguments.items()}


def pack_members(packs, arguments: Arguments) -> dict:
    """Every array of the kernel's ``packs`` (its pack arguments, in the roles' order) by name
    (called at compile time, for the namespace ``S``)."""
    return {name: getattr(pack, name) for pack, role in zip(packs, arguments) for name in arguments[role]}


__all__ = ["DTYPES", "fill_packs", "pack_members", "pack_types"]
