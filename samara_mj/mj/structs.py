"""Byte offsets of fields of MuJoCo's C structs, from MuJoCo's own description of its headers.

The native passive callback is handed raw ``mjModel*`` and ``mjData*`` pointers and must find a
few fields in them (``nuserdata``; ``time``, ``qpos``, ``qvel``, ``qfrc_passive``, ``userdata``).
MuJoCo's Python package ships ``mujoco.introspect``, the parsed declarations of ``mjmodel.h`` and
``mjdata.h`` that its own bindings are generated from; the structs are rebuilt here as
``ctypes.Structure`` types, and ctypes lays them out by the platform's C rules. Every offset is
then checked against a live model and data (the pointer read at the offset must be the array
the bindings expose), so a MuJoCo whose layout differs from its description fails loudly at
import, never silently.
"""
from __future__ import annotations

import ctypes
import functools
import math

import mujoco
import numpy as np
from mujoco.introspect import ast_nodes, enums, structs

_PRIMITIVES = {
    "int": ctypes.c_int, "unsigned int": ctypes.c_uint, "char": ctypes.c_char,
    "unsigned char": ctypes.c_ubyte, "float": ctypes.c_float, "double": ctypes.c_double,
    "size_t": ctypes.c_size_t, "uintptr_t": ctypes.c_size_t, "int64_t": ctypes.c_int64,
    "uint64_t": ctypes.c_uint64, "mjtNum": ctypes.c_double, "mjtByte": ctypes.c_ubyte,
    "mjtBool": ctypes.c_ubyte, "mjtSize": ctypes.c_int64, "mjtInt": ctypes.c_int,
}


def _ctype(t):
    if isinstance(t, ast_nodes.PointerType):
        return ctypes.c_void_p
    if isinstance(t, ast_nodes.ArrayType):
        return _ctype(t.inner_type) * math.prod(t.extents)
    if isinstance(t, ast_nodes.ValueType):
        name = t.name
        if name in _PRIMITIVES:
            return _PRIMITIVES[name]
        if name in structs.STRUCTS:
            return struct_type(name)
        if name in enums.ENUMS:
            return ctypes.c_int
    if isinstance(t, (ast_nodes.AnonymousStructDecl, ast_nodes.AnonymousUnionDecl)):
        return _anonymous(t)
    raise TypeError(f"no ctypes equivalent for MuJoCo type {t!r}")


def _anonymous(decl):
    base = ctypes.Union if isinstance(decl, ast_nodes.AnonymousUnionDecl) else ctypes.Structure
    return type("anon", (base,), {"_fields_": [(f.name, _ctype(f.type)) for f in decl.fields]})


@functools.lru_cache(maxsize=None)
def struct_type(name: str) -> type[ctypes.Structure]:
    """A ctypes Structure with the fields of MuJoCo's struct `name` (e.g. "mjData")."""
    decl = structs.STRUCTS[name]
    fields = []
    for f in decl.fields:
        if isinstance(f, (ast_nodes.AnonymousStructDecl, ast_nodes.AnonymousUnionDecl)):
            fields.append((f"_anon{len(fields)}", _anonymous(f)))
        else:
            fields.append((f.name, _ctype(f.type)))
    return type(name, (ctypes.Structure,), {"_fields_": fields})


def offset(struct: str, field: str) -> int:
    """Byte offset of `field` in MuJoCo's struct `struct`."""
    return getattr(struct_type(struct), field).offset


@functools.lru_cache(maxsize=None)
def checked_offsets() -> dict[str, int]:
    """The offsets the callback needs, checked on a live model and data; raises RuntimeError
    when MuJoCo's memory does not match its own description."""
    out = {
        "model.nuserdata": offset("mjModel", "nuserdata"),
        "data.time": offset("mjData", "time"),
        "data.qpos": offset("mjData", "qpos"),
        "data.qvel": offset("mjData", "qvel"),
        "data.qfrc_passive": offset("mjData", "qfrc_passive"),
        "data.userdata": offset("mjData", "userdata"),
    }
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><size nuserdata="7"/><worldbody><body><freejoint/><geom size=".1"/></body>'
        '</worldbody></mujoco>')
    d = mujoco.MjData(m)
    d.time = 1234.5

    def read(addr, ctype):
        return ctype.from_address(addr).value

    problems = []
    if read(m._address + out["model.nuserdata"], ctypes.c_int64) != m.nuserdata:
        problems.append("nuserdata")
    if read(d._address + out["data.time"], ctypes.c_double) != d.time:
        problems.append("time")
    for name, arr in (("qpos", d.qpos), ("qvel", d.qvel), ("qfrc_passive", d.qfrc_passive),
                      ("userdata", d.userdata)):
        if read(d._address + out[f"data.{name}"], ctypes.c_void_p) != np.asarray(arr).ctypes.data:
            problems.append(name)
    if problems:
        raise RuntimeError(f"MuJoCo {mujoco.__version__}: the fields {', '.join(problems)} are not "
                           "where mujoco.introspect says; the aerodynamic callback cannot run")
    return out


__all__ = ["checked_offsets", "offset", "struct_type"]
