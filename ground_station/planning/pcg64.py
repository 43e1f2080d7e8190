"""NumPy's default bit generator (PCG64) and its uniform, normal and exponential draws, inlined for the search.

The search kernel draws ~1200 variates an iteration (Algorithm alg:bass_srrtstar_cn's Thompson
step over K regions); through numba's `np.random.Generator` support each draw is a call through
a function pointer into the bit generator (4 to 6 ns). Here the 128-bit state lives in a
uint64[4] array (state low/high, increment low/high); a loop loads it into a tuple (`load`),
threads it through the draws, which LLVM keeps in registers, and writes it back once (`store`).
The draws are NumPy's own algorithms (53-bit doubles, the 256-layer ziggurats with numba's copies
of NumPy's tables), so a stream gives exactly what `np.random.default_rng(seed)` gives, draw for
draw (tests/test_planning_pcg64.py).
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from numba.np.random._constants import (fe_double, fi_double, ke_double, ki_double, we_double, wi_double,
                                        ziggurat_exp_r, ziggurat_nor_inv_r, ziggurat_nor_r)

from cable_lift_common.compiled import njit, njit_no_arrays
from cable_lift_common.so3 import Array

# Tables as int64 / float64 module constants (numba freezes global arrays): signed comparisons and
# int -> double conversions (x86 has no uint64 -> double instruction).
_KI, _WI, _FI = ki_double.astype(np.int64), wi_double.copy(), fi_double.copy()
_KE, _WE, _FE = ke_double.astype(np.int64), we_double.copy(), fe_double.copy()
_NOR_R, _NOR_INV_R, _EXP_R = float(ziggurat_nor_r), float(ziggurat_nor_inv_r), float(ziggurat_exp_r)
_TWO_M53 = 1.0 / 9007199254740992.0
_U3, _U8, _U11 = np.uint64(3), np.uint64(8), np.uint64(11)
_MASK52, _MASK_FF, _ONE = np.int64(0x000FFFFFFFFFFFFF), np.int64(0xFF), np.int64(1)
_MULTIPLIER = 0x2360ED051FC65DA44385DF649FCCF645  # PCG64's 128-bit LCG multiplier


def new_stream(seed: int | np.random.SeedSequence) -> Array:
    """The uint64[4] state of np.random.PCG64(seed): the same stream as np.random.default_rng(seed)."""
    st = np.random.PCG64(seed).state["state"]
    low = (1 << 64) - 1
    return np.array([st["state"] & low, st["state"] >> 64, st["inc"] & low, st["inc"] >> 64], dtype=np.uint64)


@intrinsic
def _step(typingctx, s0, s1, s2, s3):  # noqa: ANN001, ANN202 - a numba intrinsic
    """PCG64 XSL-RR: state = state * M + inc (mod 2^128), output the xor-folded, rotated new state."""
    u64 = types.uint64
    result = types.UniTuple(u64, 5)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        i64, i128 = ir.IntType(64), ir.IntType(128)
        shift = ir.Constant(i128, 64)

        def join(lo, hi):  # noqa: ANN001, ANN202
            return builder.or_(builder.zext(lo, i128), builder.shl(builder.zext(hi, i128), shift))

        state = builder.add(builder.mul(join(args[0], args[1]), ir.Constant(i128, _MULTIPLIER)), join(args[2], args[3]))
        lo, hi = builder.trunc(state, i64), builder.trunc(builder.lshr(state, shift), i64)
        folded = builder.xor(hi, lo)
        rotate = builder.module.declare_intrinsic("llvm.fshr", [i64], ir.FunctionType(i64, [i64, i64, i64]))
        out = builder.call(rotate, [folded, folded, builder.lshr(hi, ir.Constant(i64, 58))])
        return context.make_tuple(builder, result, [out, lo, hi, args[2], args[3]])

    return result(u64, u64, u64, u64), codegen


@njit(inline="always")
def load(state: Array) -> tuple:
    """The state as a 4-tuple, to thread through a loop of draws."""
    return state[0], state[1], state[2], state[3]


@njit(inline="always")
def store(state: Array, s: tuple) -> None:
    """Write a threaded 4-tuple back."""
    state[0], state[1], state[2], state[3] = s[0], s[1], s[2], s[3]


@njit(inline="always")
def next_u64(s: tuple) -> tuple:
    """(64 random bits, new state)."""
    r, a, b, c, d = _step(s[0], s[1], s[2], s[3])
    return r, (a, b, c, d)


@njit(inline="always")
def uniform(s: tuple) -> tuple:
    """(U[0, 1) double, new state): Generator.random()."""
    r, s = next_u64(s)
    return np.int64(r >> _U11) * _TWO_M53, s


@njit(inline="always")
def _normal_layer(r: np.uint64) -> tuple:
    """NumPy's ziggurat step for the normal from 64 bits: (layer, |mantissa|, candidate x, x inside its layer)."""
    ri = np.int64(r >> _U8)  # below 2^56: exact as a signed integer
    idx = np.int64(r) & _MASK_FF
    rabs = (ri >> 1) & _MASK52
    x = rabs * _WI[idx]
    if ri & _ONE:
        x = -x
    return idx, rabs, x, rabs < _KI[idx]


@njit_no_arrays
def _normal_tail(idx, rabs, x, s):  # noqa: ANN001, ANN202 - the ~1 % path, kept out of line
    """NumPy's random_standard_normal after a draw fell outside its ziggurat layer."""
    while True:
        if idx == 0:
            while True:
                u, s = uniform(s)
                xx = -_NOR_INV_R * np.log1p(-u)
                u, s = uniform(s)
                if -np.log1p(-u) * 2.0 > xx * xx:
                    return (-(_NOR_R + xx) if (rabs >> 8) & _ONE else _NOR_R + xx), s
        else:
            u, s = uniform(s)
            if (_FI[idx - 1] - _FI[idx]) * u + _FI[idx] < np.exp(-0.5 * x * x):
                return x, s
        r, s = next_u64(s)
        idx, rabs, x, inside = _normal_layer(r)
        if inside:
            return x, s


@njit(inline="always")
def normal(s: tuple) -> tuple:
    """(N(0, 1) double, new state): Generator.standard_normal(), NumPy's ziggurat."""
    r, s = next_u64(s)
    idx, rabs, x, inside = _normal_layer(r)
    if inside:
        return x, s
    return _normal_tail(idx, rabs, x, s)


@njit(inline="always")
def _exponential_layer(r: np.uint64) -> tuple:
    """NumPy's ziggurat step for the exponential from 64 bits: (layer, candidate x, x inside its layer)."""
    ri = np.int64(r >> _U3)
    idx = ri & _MASK_FF
    ri >>= 8
    return idx, ri * _WE[idx], ri < _KE[idx]


@njit_no_arrays
def _exponential_tail(idx, x, s):  # noqa: ANN001, ANN202 - the rare path, kept out of line
    """NumPy's random_standard_exponential after a draw fell outside its ziggurat layer."""
    while True:
        if idx == 0:
            u, s = uniform(s)
            return _EXP_R - np.log1p(-u), s
        u, s = uniform(s)
        if (_FE[idx - 1] - _FE[idx]) * u + _FE[idx] < np.exp(-x):
            return x, s
        r, s = next_u64(s)
        idx, x, inside = _exponential_layer(r)
        if inside:
            return x, s


@njit(inline="always")
def exponential(s: tuple) -> tuple:
    """(Exp(1) double, new state): Generator.standard_exponential(), NumPy's ziggurat."""
    r, s = next_u64(s)
    idx, x, inside = _exponential_layer(r)
    if inside:
        return x, s
    return _exponential_tail(idx, x, s)


@njit_no_arrays
def random(state: Array) -> float:
    """One U[0, 1) draw from the stream in place (for the search's single draws)."""
    u, s = uniform(load(state))
    store(state, s)
    return u
