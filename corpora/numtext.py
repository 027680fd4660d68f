"""A numeric table in delimited text, parsed in one compiled pass.

``numpy.loadtxt`` spends about 150 ns on each number (0.14 s for a minute of five-channel EMG at
4 kHz, the largest part of reading it); this pass takes a few ns per byte.  It accepts only the
plain case (numbers, the delimiter, blank lines, ``#`` comment lines, spaces, CR LF or LF line
ends) and reports anything else, so that the caller falls back to the parsers that name the
problem (corpora.emg).

Rounding: a number of at most 15 significant digits with a decimal exponent within +-22 is
converted exactly (Clinger 1990, "How to read floating point numbers accurately", the fast
path: the digits are an exact double, 10^k is an exact double, one correctly rounded multiply
or divide).  Longer numbers (e.g. time stamps printed with 17-19 digits) take three rounded
operations (the 19 leading digits to a double, 10^k, the product) and come within two units in
the last place of the correctly rounded value (tests/test_emg.py checks both against numpy).
"""

from __future__ import annotations

import numpy as np
from numba import njit

OK = 0
IRREGULAR = 1  # anything but the plain case: the caller falls back

_POW10 = np.array([float(f"1e{k}") for k in range(309)])  # correctly rounded (exact up to 1e22)
_SPACE, _TAB, _CR, _LF, _HASH = 32, 9, 13, 10, 35
_PLUS, _MINUS, _DOT, _E, _e = 43, 45, 46, 69, 101


@njit(cache=True, nogil=True)
def parse_table(buf, delim, ncol, pow10, out):
    """Parse rows of ``ncol`` numbers separated by byte ``delim`` from the bytes ``buf`` into
    ``out`` (flat, row-major, large enough).  Returns (status, rows)."""
    n = buf.shape[0]
    i = 0
    rows = 0
    k = 0
    while i < n:
        # ---- start of a line: blank, comment or data ---------------------------------------
        j = i
        while j < n and (buf[j] == _SPACE or (buf[j] == _TAB and delim != _TAB)):
            j += 1
        if j >= n:
            break
        c = buf[j]
        if c == _LF or c == _CR or c == _HASH:
            while j < n and buf[j] != _LF:
                j += 1
            i = j + 1
            continue
        i = j
        field = 0
        while True:
            # ---- one number --------------------------------------------------------------
            while i < n and (buf[i] == _SPACE or (buf[i] == _TAB and delim != _TAB)):
                i += 1
            neg = False
            if i < n and (buf[i] == _MINUS or buf[i] == _PLUS):
                neg = buf[i] == _MINUS
                i += 1
            mant = np.uint64(0)
            sig = 0  # significant digits kept in mant
            exp10 = 0
            digits = 0
            frac = False  # past the decimal point
            while i < n:
                if buf[i] == _DOT and not frac:
                    frac = True
                    i += 1
                    continue
                if not 48 <= buf[i] <= 57:
                    break
                d = buf[i] - 48
                if sig < 19:  # a digit kept (leading zeros only move the decimal exponent)
                    if sig > 0 or d != 0:
                        mant = mant * np.uint64(10) + np.uint64(d)
                        sig += 1
                    if frac:
                        exp10 -= 1
                elif not frac:  # an integer digit beyond the 19 kept
                    exp10 += 1
                digits += 1
                i += 1
            if digits == 0:
                return IRREGULAR, rows
            if i < n and (buf[i] == _E or buf[i] == _e):
                i += 1
                eneg = False
                if i < n and (buf[i] == _MINUS or buf[i] == _PLUS):
                    eneg = buf[i] == _MINUS
                    i += 1
                e = 0
                ed = 0
                while i < n and 48 <= buf[i] <= 57:
                    if e < 100000:
                        e = e * 10 + (buf[i] - 48)
                    ed += 1
                    i += 1
                if ed == 0:
                    return IRREGULAR, rows
                exp10 += -e if eneg else e
            if mant == np.uint64(0):
                v = 0.0
            elif sig <= 15 and -22 <= exp10 <= 22:
                v = float(mant) * pow10[exp10] if exp10 >= 0 else float(mant) / pow10[-exp10]
            elif exp10 > 308:
                v = np.inf
            elif exp10 < -(308 + 40):
                v = 0.0
            elif exp10 >= 0:
                v = float(mant) * pow10[exp10]
            elif exp10 >= -308:
                v = float(mant) / pow10[-exp10]
            else:  # 10^-exp10 is not a double
                v = float(mant) / pow10[-exp10 - 40] / pow10[40]
            if k >= out.shape[0]:
                return IRREGULAR, rows
            out[k] = -v if neg else v
            k += 1
            field += 1
            # ---- what follows the number -------------------------------------------------
            while i < n and (buf[i] == _SPACE or (buf[i] == _TAB and delim != _TAB)):
                i += 1
            if i < n and buf[i] == delim:
                if field >= ncol:
                    return IRREGULAR, rows
                i += 1
                continue
            if i < n and buf[i] == _CR:
                i += 1
            if i < n and buf[i] != _LF:
                return IRREGULAR, rows
            if field != ncol:
                return IRREGULAR, rows
            rows += 1
            i += 1
            break
    return OK, rows


#: a text of at least this many bytes is parsed in two halves on two threads, when allowed
SPLIT_BYTES = 1 << 20


def _parse_part(buf, delim: int, ncol: int):
    """(status, the rows (rows, ncol)) of a part of the text that starts at a line's start."""
    bound = int(np.count_nonzero(buf == delim)) + int(np.count_nonzero(buf == _LF)) + 1
    out = np.empty(bound)
    status, rows = parse_table(buf, np.uint8(delim), ncol, _POW10, out)
    return status, out[: rows * ncol].reshape(rows, ncol)


def parse(text, delim: str, ncol: int, threads: int = 1):
    """The table (rows, ncol) of a plain numeric text (str, or ASCII bytes), or None if it is
    not plain.  With ``threads = 2`` a text of :data:`SPLIT_BYTES` or more is cut after the first
    line end at or past its middle and the halves are parsed at once (parse_table runs without
    the GIL): each number is parsed alone, so the table is the same to the bit."""
    try:
        raw = text.encode("ascii") if isinstance(text, str) else bytes(text)
    except UnicodeEncodeError:
        return None
    if not raw.isascii():  # (bytes given)
        return None
    if len(delim) != 1:
        return None
    buf = np.frombuffer(raw, dtype=np.uint8)
    d = ord(delim)
    cut = raw.find(b"\n", buf.size // 2) + 1 if threads >= 2 and buf.size >= SPLIT_BYTES else 0
    if cut > 0:
        from .threads import beside

        second = beside(lambda: _parse_part(buf[cut:], d, ncol), "corpora-parse")
        try:
            first = _parse_part(buf[:cut], d, ncol)
        finally:
            rest = second()  # (waited for even when the first half failed; its own error, if any, raised)
        parts = [first, rest]
    else:
        parts = [_parse_part(buf, d, ncol)]
    if any(status != OK for status, _ in parts):
        return None
    table = parts[0][1] if len(parts) == 1 else np.concatenate([t for _, t in parts])
    return table if table.shape[0] else None
