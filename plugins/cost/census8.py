"""Census costs straight into an 8-bit volume (H x W x D), the layout semi-global matching
reads: no float volume of similarities is made and quantised afterwards.

Entry d of pixel (y, x) is the 8-bit cost ``plugins/selector/sgm.py`` makes of census's
similarity on one-pixel support, round((1 - s) * 255) for s = 1 - h / bits and the Hamming
distance h between the codes of left (y, x) and right (y, x - dmin - d); 255 where that
right pixel is outside the image. s comes from the float path's own function
(``fraction_score``), with its flags, so that the two give the same costs to the bit.
"""
from __future__ import annotations

import numpy as np

from fusionstereo.matching import jit

from . import window3

# this module is imported where its kernels run (Census.costs8): its popcount is an LLVM
# intrinsic, made with numba itself; fraction_score, which its kernels call, numba's first.
# Its kernels are jit's (numba's dispatchers at once, loading as the others do)
jit.load_numba()
jit.bind(window3.__name__)
from numba import types  # noqa: E402  (numba is imported just above)
from numba.extending import intrinsic  # noqa: E402

njit, prange = jit.njit, jit.prange

FAST, fraction_score = window3.FAST, window3.fraction_score


@intrinsic
def ctpop64(typingctx, value):
    """Set bits of a uint64 by LLVM's ctpop: unlike a SWAR count, it vectorises (AVX2 counts
    four codes a step by nibble lookups)."""
    sig = types.uint64(types.uint64)

    def codegen(context, builder, signature, args):
        return builder.ctpop(args[0])

    return sig, codegen


@njit(cache=True, nogil=True, fastmath=FAST, inline="always")
def _cost(h, inv):
    """The 8-bit cost of Hamming distance h: round((1 - s) * 255) as the float path's s is
    quantised (plugins/selector/sgm.py, quantise_costs)."""
    s = fraction_score(np.float32(h), np.float32(1.0), np.float32(1.0), inv, np.float32(0.0))
    return np.uint8((1.0 - s) * 255.0 + 0.5)


@njit(cache=True, nogil=True, parallel=True, fastmath=FAST)
def hamming_costs(cl, cr, dmin, bits, out):
    """out (H x W x D uint8) = the cost of popcount(cl[y, x] ^ cr[y, x - dmin - d]), 255
    where the right pixel is outside; returns the H x W mask of pixels with one inside at
    least."""
    H, W = cl.shape
    D = out.shape[2]
    inv = np.float32(1.0 / bits)
    defined = np.zeros((H, W), np.bool_)
    for y in prange(H):
        for x in range(W):
            lo = max(0, x - dmin - W + 1)
            hi = max(lo, min(D, x - dmin + 1))
            defined[y, x] = hi > lo
            for d in range(lo):
                out[y, x, d] = np.uint8(255)
            c = cl[y, x]
            # right pixel x - dmin - d for d in [lo, hi): indices that count down, unsigned
            # (no wraparound test in the loop)
            base = np.uint64(x - dmin - lo)
            for k in range(hi - lo):
                h = ctpop64(c ^ cr[y, base - np.uint64(k)])
                out[y, x, np.uint64(lo) + np.uint64(k)] = _cost(h, inv)
            for d in range(hi, D):
                out[y, x, d] = np.uint8(255)
    return defined
