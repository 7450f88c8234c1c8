"""Reed-Solomon error correction over GF(256) as QR codes use it (ISO 18004 7.5.2; x^8 + x^4 + x^3 + x^2 + 1,
generator roots alpha^0 .. alpha^(ec-1)), with erasures.

Each block: its syndromes; where they are not all zero, the erasures' locator, the Forney syndromes, the errors'
locator by Berlekamp-Massey, the roots by Chien search and the values by Forney's formula; then the syndromes again,
which must all be zero. A block is corrected only within its capacity, 2 * errors + erasures <= ec - p (p: the
misdecode protection codewords of the smallest symbols), and only when the locator has exactly as many roots
inside the block as its degree: a received word farther than that from every codeword is refused, never "corrected"
into another one (docs/tuning.md, "Grid decoder").
"""
from __future__ import annotations

import numpy as np

from ..jit import njit


def _tables():
    exp = np.zeros(512, np.int32)
    log = np.zeros(256, np.int32)
    x = 1
    for i in range(255):
        exp[i] = x
        log[x] = i
        x <<= 1
        if x & 0x100:
            x ^= 0x11D
    exp[255:510] = exp[:255]
    return exp, log


EXP, LOG = _tables()
# POWER_MUL[j, x] = x * alpha^j: the syndromes' Horner steps as lookups, without a branch for zero
POWER_MUL = np.array([[EXP[LOG[x] + j] if x else 0 for x in range(256)] for j in range(32)], np.int64)


@njit
def _mul(a, b):
    if a == 0 or b == 0:
        return 0
    return EXP[LOG[a] + LOG[b]]


@njit
def _syndromes(cw, off, n, nsym, out):
    """out[j] = the block's polynomial at alpha^j (c_0 the highest power); True when any is not zero."""
    any_ = False
    for j in range(nsym):
        s = 0
        for i in range(n):
            s = POWER_MUL[j, s] ^ np.int64(cw[off + i])
        out[j] = s
        if s != 0:
            any_ = True
    return any_


@njit
def _poly_at(p, deg, x):
    """p(x), p lowest power first, degree deg."""
    y = 0
    for k in range(deg, -1, -1):
        y = _mul(y, x) ^ p[k]
    return y


@njit
def correct_block(cw, off, n, nsym, limit, erased):
    """Corrects cw[off:off + n] (one block, uint8) in place: the codewords changed (0 when none), or -1 when the
    block is farther than `limit` (= ec - p, in erasures + 2 * errors) from every codeword. erased: uint8 like cw,
    1 where a codeword is known to be unreliable."""
    synd = np.zeros(nsym, np.int32)
    if not _syndromes(cw, off, n, nsym, synd):
        return 0
    f = 0
    for i in range(n):
        if erased[off + i]:
            f += 1
    if f > limit:
        return -1
    # the erasures' locator: prod (1 + X_k z), X = alpha^(n - 1 - position)
    gamma = np.zeros(nsym + 1, np.int32)
    gamma[0] = 1
    gd = 0
    for i in range(n):
        if erased[off + i]:
            x = EXP[n - 1 - i]
            for k in range(gd + 1, 0, -1):
                gamma[k] ^= _mul(gamma[k - 1], x)
            gd += 1
    # Forney syndromes: coefficients f .. nsym - 1 of gamma * S, which the errors alone explain
    m = nsym - f
    t = np.zeros(max(m, 1), np.int32)
    for j in range(m):
        v = 0
        for k in range(f + 1):
            v ^= _mul(gamma[k], synd[j + f - k])
        t[j] = v
    # Berlekamp-Massey (Massey's form) on them: the errors' locator c of length L
    c = np.zeros(nsym + 1, np.int32)
    b = np.zeros(nsym + 1, np.int32)
    c[0] = 1
    b[0] = 1
    L = 0
    shift = 1
    bb = 1
    for r in range(m):
        d = t[r]
        for i in range(1, L + 1):
            d ^= _mul(c[i], t[r - i])
        if d == 0:
            shift += 1
            continue
        coef = EXP[(LOG[d] - LOG[bb]) % 255]
        if 2 * L <= r:
            prev = c.copy()
            for i in range(nsym + 1 - shift):
                c[i + shift] ^= _mul(coef, b[i])
            L = r + 1 - L
            b[:] = prev
            bb = d
            shift = 1
        else:
            for i in range(nsym + 1 - shift):
                c[i + shift] ^= _mul(coef, b[i])
            shift += 1
    if 2 * L + f > limit:
        return -1
    # the errata's locator psi = c * gamma, and the evaluator omega = S * psi mod z^nsym
    deg = L + f
    psi = np.zeros(nsym + 1, np.int32)
    for i in range(L + 1):
        if c[i] != 0:
            for k in range(gd + 1):
                psi[i + k] ^= _mul(c[i], gamma[k])
    if psi[deg] == 0:
        return -1
    omega = np.zeros(nsym, np.int32)
    for i in range(nsym):
        v = 0
        for k in range(min(i, deg) + 1):
            v ^= _mul(synd[i - k], psi[k])
        omega[i] = v
    # Chien search over the block's positions, Forney's values
    pos = np.zeros(deg, np.int32)
    val = np.zeros(deg, np.int32)
    found = 0
    for i in range(n):
        e = n - 1 - i                       # X = alpha^e
        xinv = EXP[(255 - e) % 255]
        if _poly_at(psi, deg, xinv) != 0:
            continue
        if found == deg:
            return -1
        num = _poly_at(omega, nsym - 1, xinv)
        den = 0                             # psi'(xinv): the odd powers' coefficients
        for k in range(1, deg + 1, 2):
            term = psi[k]
            if term != 0 and k > 1:
                term = EXP[(LOG[term] + LOG[xinv] * (k - 1)) % 255]
            den ^= term
        if den == 0:
            return -1
        pos[found] = i
        val[found] = _mul(EXP[e], EXP[(LOG[num] - LOG[den]) % 255]) if num != 0 else 0
        found += 1
    if found != deg:
        return -1
    changed = 0
    for k in range(deg):
        if val[k] != 0:
            cw[off + pos[k]] ^= val[k]
            changed += 1
    if _syndromes(cw, off, n, nsym, synd):
        for k in range(deg):                # not a codeword after all: leave the block as it came
            cw[off + pos[k]] ^= val[k]
        return -1
    return changed


@njit
def correct_blocks(cw, offsets, lengths, nsym, limit, erased):
    """correct_block on every block of a symbol (laid end to end in cw): the codewords changed in all, or -1
    when a block cannot be corrected (the others may be corrected already)."""
    total = 0
    for k in range(len(offsets)):
        r = correct_block(cw, offsets[k], lengths[k], nsym, limit, erased)
        if r < 0:
            return -1
        total += r
    return total
