"""Praat TextGrids: a reader for the long and the short text format, and a writer of the long one.

A TextGrid is a time domain (``xmin``, ``xmax`` in seconds) and a list of tiers.  An interval
tier ("IntervalTier") tiles its domain with labelled intervals; a point tier ("TextTier")
holds labelled time points.  The model here is three frozen dataclasses::

    TextGrid(xmin_s, xmax_s, tiers)
    IntervalTier(name, intervals=((xmin_s, xmax_s, text), ...))
    PointTier(name, points=((t_s, mark), ...))

Both text formats are described in the Praat manual, "TextGrid file formats" (Boersma &
Weenink, Praat: doing phonetics by computer, https://www.fon.hum.uva.nl/praat/manual/TextGrid_file_formats.html).
The short format is the long one without its labels: Praat's reader takes the numbers, the
strings ("..." with ``""`` for a quote inside) and the flags (``<exists>``) in order and skips
everything else (labels such as ``xmin =``, indices in square brackets, comments after ``!``),
and so does :func:`read_textgrid`; one parser reads both formats.

Encodings: Praat writes a text file in ASCII when it can and in UTF-16 (big-endian, with a
byte-order mark) when a label is not ASCII; other tools (Montreal Forced Aligner, ELAN, the
Python ``textgrid``/``tgt`` packages) write UTF-8, some with a BOM.  The reader detects UTF-16
and UTF-8 by the BOM (and UTF-16 without one by its NUL bytes); otherwise the file must be UTF-8.

Every problem with a file is a :class:`corpora.ParameterError` whose message starts with the
file name and gives the line and what was expected there.  The file must be a regular file of at
most :data:`MAX_TEXTGRID_BYTES` holding at most :data:`MAX_TOKENS` numbers, strings and flags: a
device (``/dev/zero``), a FIFO or a folder is refused before anything is read
(docs/reliability.md, "Bounded inputs").
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from .errors import ParameterError
from .files import open_regular

#: the largest TextGrid read (bytes): an hour of phones and words in the long format is about 7 MB
MAX_TEXTGRID_BYTES = 16_000_000
#: the most numbers, strings and flags a TextGrid may hold (about a million intervals; the
#: tokens of an hour of phones and words are about 250 000)
MAX_TOKENS = 3_000_000

INTERVAL_CLASS = "IntervalTier"
POINT_CLASS = "TextTier"
FILE_TYPES = ("ooTextFile", "ooTextFile short")  # the second: the short format of Praat before 5.3
#: slack on the order of times (s): tools that print times rounded can make a boundary
#: read as 0.30000000000000004 in one interval and 0.3 in the next
TOLERANCE_S = 1e-9


@dataclass(frozen=True)
class IntervalTier:
    """An interval tier: ``intervals`` is a tuple of (xmin_s, xmax_s, text) in time order.

    ``xmin_s``/``xmax_s`` are the tier's own domain, None for the TextGrid's (the usual case;
    Praat lets a tier's domain differ from the grid's, and a tier read from a file keeps its own
    only when it differs)."""

    name: str
    intervals: tuple = ()
    xmin_s: float | None = None
    xmax_s: float | None = None

    def __post_init__(self):
        _check_tier(self, "intervals", lambda a, b, t: (float(a), float(b), str(t)), "(xmin_s, xmax_s, text) triples")


@dataclass(frozen=True)
class PointTier:
    """A point tier (Praat's "TextTier"): ``points`` is a tuple of (t_s, mark) in time order.

    ``xmin_s``/``xmax_s``: the tier's own domain, None for the TextGrid's."""

    name: str
    points: tuple = ()
    xmin_s: float | None = None
    xmax_s: float | None = None

    def __post_init__(self):
        _check_tier(self, "points", lambda t, m: (float(t), str(m)), "(t_s, mark) pairs")


@dataclass(frozen=True)
class TextGrid:
    """A TextGrid: the time domain [xmin_s, xmax_s] in seconds and its tiers, in file order."""

    xmin_s: float
    xmax_s: float
    tiers: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "xmin_s", float(self.xmin_s))
        object.__setattr__(self, "xmax_s", float(self.xmax_s))
        object.__setattr__(self, "tiers", tuple(self.tiers))

    def tier(self, name: str):
        """The first tier called ``name``, or None."""
        return next((t for t in self.tiers if t.name == name), None)


def _check_tier(tier, items: str, item, what: str):
    """A tier's fields made what they must be: its name a str, each of its ``items`` made by
    ``item`` (else ParameterError: the tier's ``items`` must be ``what``), its domain floats or None."""
    object.__setattr__(tier, "name", str(tier.name))
    try:
        object.__setattr__(tier, items, tuple(item(*x) for x in getattr(tier, items)))
    except (TypeError, ValueError):
        raise ParameterError(f"{type(tier).__name__} {tier.name!r}: {items} must be {what}, times in seconds") from None
    for f in ("xmin_s", "xmax_s"):
        v = getattr(tier, f)
        object.__setattr__(tier, f, None if v is None else float(v))


# --- reading -----------------------------------------------------------------------------------

#: one lexical item of a Praat text file; Praat's reader skips labels, ``[index]`` and ``! comments``
_TOKEN = re.compile(r"""
    (?P<space>\s+)
  | (?P<comment>![^\n]*)
  | (?P<string>"(?:[^"]|"")*")
  | (?P<open>")
  | (?P<flag><[A-Za-z]+>)
  | (?P<index>\[[^\]\n]*\])
  | (?P<undefined>--undefined--)
  | (?P<number>[-+]?\.?\d[\w.+\-]*)
  | (?P<word>[A-Za-z_][\w]*\??)
  | (?P<punct>[=:])
  | (?P<other>.)
""", re.X | re.S)  # fmt: skip


@dataclass(frozen=True, slots=True)
class _Token:
    kind: str  # "string" | "number" | "flag"
    value: object
    line: int


def shown(path, limit: int = 200) -> str:
    """A file name as an error message shows it: control, bidirectional and other unprintable
    characters escaped (so a name cannot break the message's one line or rewrite it), a very
    long one shortened."""
    s = str(path)
    if not s.isprintable():
        s = s.encode("unicode_escape").decode("ascii")
    return s if len(s) <= limit else f"{s[: limit // 2]}...{s[-limit // 4 :]} ({len(s)} characters)"


def _read_bytes(path: Path, name: str) -> bytes:
    """The bytes of the TextGrid ``path`` (``name``: as the messages show it): a regular file of
    at most MAX_TEXTGRID_BYTES."""
    try:
        with open_regular(path, max_bytes=MAX_TEXTGRID_BYTES, what="TextGrid") as f:
            data = f.read(MAX_TEXTGRID_BYTES + 1)
    except ParameterError as exc:
        raise ParameterError(str(exc).replace(str(path), name, 1)) from None
    except ValueError:  # a NUL byte in the name
        raise ParameterError(f"{name}: cannot read the TextGrid (a NUL byte in its name)") from None
    except OSError as exc:
        raise ParameterError(f"{name}: cannot read ({exc.strerror})") from None
    if len(data) > MAX_TEXTGRID_BYTES:
        raise ParameterError(f"{name}: over the limit of {MAX_TEXTGRID_BYTES} bytes for a TextGrid")
    return data


def _decode(raw: bytes, path) -> str:
    """The text of a TextGrid file's bytes ``raw``: UTF-16 or UTF-8 by the byte-order mark; UTF-16
    without one when NUL bytes say so (ASCII in UTF-16 has a NUL in every other byte); else UTF-8.
    ``path`` names the file in the error."""
    if raw.startswith(b"ooBinaryFile"):
        raise ParameterError(f"{path}: a binary Praat file; save the TextGrid as a text file "
                             "(Praat: Save as text file)")  # fmt: skip
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        codec = "utf-16"
    elif raw.startswith(b"\xef\xbb\xbf"):
        codec = "utf-8-sig"
    elif b"\x00" in raw[:200]:
        head = raw[:200]
        codec = "utf-16-be" if head[0::2].count(0) > head[1::2].count(0) else "utf-16-le"
    else:
        codec = "utf-8"
    try:
        return raw.decode(codec)
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1 if codec.startswith("utf-8") else None
        where = f", line {line}" if line else ""
        raise ParameterError(f"{path}{where}: not {codec.upper().replace('-SIG', '')} text (byte {exc.start}); "
                             "a TextGrid must be UTF-8 or UTF-16") from None  # fmt: skip


def _tokens(text: str, path) -> list:
    """The numbers, strings and flags of a Praat text file's ``text``, each with its line number
    (labels, ``[index]`` and comments skipped, as Praat's reader does); ``path`` names the file
    in the error."""
    out, line = [], 1
    for m in _TOKEN.finditer(text):
        kind, s = m.lastgroup, m.group()
        if len(out) >= MAX_TOKENS and kind in ("string", "number", "undefined", "flag"):
            raise ParameterError(f"{path}, line {line}: more than {MAX_TOKENS} numbers, strings and flags "
                                 "(MAX_TOKENS: about a million intervals); split the TextGrid")  # fmt: skip
        if kind == "string":
            out.append(_Token("string", s[1:-1].replace('""', '"'), line))
        elif kind == "number":
            try:
                out.append(_Token("number", float(s), line))
            except ValueError:
                raise ParameterError(f"{path}, line {line}: {s!r} is not a number") from None
        elif kind == "undefined":
            out.append(_Token("number", math.nan, line))
        elif kind == "flag":
            out.append(_Token("flag", s, line))
        elif kind == "open":
            raise ParameterError(f"{path}, line {line}: a string opens with \" and is never closed (a quote "
                                 "missing earlier in the file can move the mismatch here)")  # fmt: skip
        elif kind == "other":
            raise ParameterError(f"{path}, line {line}: unexpected {s!r} (outside a quoted string)")
        line += s.count("\n")
    return out


class _Cursor:
    """The tokens in order; every read names what it expects, so an error can say so."""

    def __init__(self, toks, path):
        self.toks, self.k, self.path = toks, 0, path

    def _next(self, kind, what):
        if self.k >= len(self.toks):
            last = self.toks[-1].line if self.toks else 1
            raise ParameterError(f"{self.path}, line {last}: the file ends where {what} was expected "
                                 "(does a 'size' count more items than the file holds?)")  # fmt: skip
        tok = self.toks[self.k]
        if tok.kind != kind:
            if tok.kind == "number":
                found = f"the number {tok.value:g}"
            else:
                found = tok.value if tok.kind == "flag" else f"the string {tok.value!r}"
            raise ParameterError(
                f"{self.path}, line {tok.line}: expected {what} (a {kind}), found {found}"
                + (" (does a 'size' match the items written?)" if self.k > 5 else "")
            )
        self.k += 1
        return tok

    def string(self, what):
        return self._next("string", what).value

    def time(self, what):
        tok = self._next("number", what)
        if not math.isfinite(tok.value):
            raise ParameterError(f"{self.path}, line {tok.line}: {what} is undefined or not finite")
        return tok.value, tok.line

    def count(self, what):
        tok = self._next("number", what)
        if not (math.isfinite(tok.value) and tok.value >= 0 and tok.value == int(tok.value)):
            raise ParameterError(f"{self.path}, line {tok.line}: {what} = {tok.value:g}; expected a whole number >= 0")
        left = len(self.toks) - self.k
        if tok.value > left:  # each item is at least one more token
            raise ParameterError(
                f"{self.path}, line {tok.line}: {what} = {tok.value:g}, but only {left} numbers "
                "and strings follow (does a 'size' count more items than the file holds?)"
            )
        return int(tok.value)

    def flag(self, what):
        return self._next("flag", what)


def read_textgrid(path) -> TextGrid:
    """Read a Praat TextGrid file (long or short text format; UTF-8 or UTF-16).

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    TextGrid
        Its tiers in file order; interval tiers as :class:`IntervalTier`, point tiers
        ("TextTier") as :class:`PointTier`.  A tier's own domain is kept only where it differs
        from the grid's.

    Raises
    ------
    ParameterError
        For a file that is not a text TextGrid, or one whose times are not finite, run backwards
        (an interval's xmax before its xmin, an interval or point before the previous one) or
        fall outside the tier's domain; the message gives the file, the line and the tier.
    """
    name = shown(path)
    cur = _Cursor(_tokens(_decode(_read_bytes(Path(path), name), name), name), name)
    path = name  # the messages below name the file as shown
    if not cur.toks:
        raise ParameterError(f"{path}: empty; not a TextGrid")
    ftype = cur.string('the file type ("ooTextFile")')
    if ftype not in FILE_TYPES:
        raise ParameterError(f"{path}, line {cur.toks[0].line}: file type {ftype!r}; "
                             'a text TextGrid has "ooTextFile"')  # fmt: skip
    oclass = cur.string('the object class ("TextGrid")')
    if oclass != "TextGrid":
        raise ParameterError(f'{path}, line {cur.toks[1].line}: object class {oclass!r}, not "TextGrid"')
    xmin, _ = cur.time("the TextGrid's xmin")
    xmax, line = cur.time("the TextGrid's xmax")
    if not xmax > xmin:
        raise ParameterError(f"{path}, line {line}: the TextGrid's xmax = {xmax:g} s must be > its xmin = {xmin:g} s")
    exists = cur.flag("the tiers flag (<exists> or <absent>)")
    if exists.value not in ("<exists>", "<absent>"):
        raise ParameterError(f"{path}, line {exists.line}: {exists.value}; expected <exists> or <absent>")
    n = cur.count("the number of tiers") if exists.value == "<exists>" else 0
    tiers = tuple(_read_tier(cur, k, (xmin, xmax)) for k in range(1, n + 1))
    if cur.k < len(cur.toks):
        raise ParameterError(f"{path}, line {cur.toks[cur.k].line}: more after the last of the {n} tiers "
                             "(does a 'size' count fewer items than the file holds?)")  # fmt: skip
    return TextGrid(xmin, xmax, tiers)


def _read_tier(cur: _Cursor, k: int, grid):
    path = cur.path
    cls = cur.string(f"the class of tier {k}")
    if cls not in (INTERVAL_CLASS, POINT_CLASS):
        raise ParameterError(f"{path}, line {cur.toks[cur.k - 1].line}: tier {k} has class {cls!r}; "
                             f"expected \"{INTERVAL_CLASS}\" or \"{POINT_CLASS}\"")  # fmt: skip
    name = cur.string(f"the name of tier {k}")
    tier = f"tier {k} ({name!r})"
    lo, _ = cur.time(f"the xmin of {tier}")
    hi, line = cur.time(f"the xmax of {tier}")
    if hi < lo:
        raise ParameterError(f"{path}, line {line}: {tier}: xmax = {hi:g} s is before xmin = {lo:g} s")
    domain = dict(xmin_s=None if lo == grid[0] else lo, xmax_s=None if hi == grid[1] else hi)
    if cls == INTERVAL_CLASS:
        items, prev = [], lo
        for j in range(1, cur.count(f"the number of intervals of {tier}") + 1):
            a, la = cur.time(f"the xmin of interval {j} of {tier}")
            b, lb = cur.time(f"the xmax of interval {j} of {tier}")
            text = cur.string(f"the text of interval {j} of {tier}")
            if b < a:
                raise ParameterError(f"{path}, line {lb}: {tier}, interval {j}: xmax = {b:g} s is before "
                                     f"xmin = {a:g} s")  # fmt: skip
            if a < prev - TOLERANCE_S:
                raise ParameterError(
                    f"{path}, line {la}: {tier}, interval {j} starts at {a:g} s, before "
                    f"{'the previous interval ends' if j > 1 else 'the tier starts'} ({prev:g} s)"
                )
            if b > hi + TOLERANCE_S:
                raise ParameterError(f"{path}, line {lb}: {tier}, interval {j} ends at {b:g} s, after the tier "
                                     f"({hi:g} s)")  # fmt: skip
            items.append((a, b, text))
            prev = b
        return IntervalTier(name, tuple(items), **domain)
    items, prev = [], lo
    for j in range(1, cur.count(f"the number of points of {tier}") + 1):
        t, lt = cur.time(f"the time of point {j} of {tier}")
        mark = cur.string(f"the mark of point {j} of {tier}")
        if t < prev - TOLERANCE_S or t > hi + TOLERANCE_S:
            raise ParameterError(f"{path}, line {lt}: {tier}, point {j} at {t:g} s is "
                                 + (f"before the previous point ({prev:g} s)" if j > 1 and t < prev - TOLERANCE_S else
                                    f"outside the tier's domain [{lo:g}, {hi:g}] s"))  # fmt: skip
        items.append((t, mark))
        prev = t
    return PointTier(name, tuple(items), **domain)


# --- writing -----------------------------------------------------------------------------------


def tiled(intervals, xmin_s: float, xmax_s: float) -> tuple:
    """``intervals`` ((xmin_s, xmax_s, text) in time order, perhaps with gaps) as Praat needs an
    interval tier: the gaps, and the stretches before the first and after the last within
    [``xmin_s``, ``xmax_s``], filled with empty intervals; intervals are clipped to the domain,
    and any left empty (zero length) after clipping are dropped."""
    out, t = [], float(xmin_s)
    for a, b, text in intervals:
        a, b = max(float(a), float(xmin_s)), min(float(b), float(xmax_s))
        if b <= a:
            continue
        if a > t:
            out.append((t, a, ""))
        out.append((max(a, t), b, str(text)))
        t = b
    if t < xmax_s:
        out.append((t, float(xmax_s), ""))
    return tuple(out)


def _num(x: float) -> str:
    """The shortest text that reads back as the same float (``1`` for 1.0, as Praat writes it)."""
    x = float(x)
    if not math.isfinite(x):
        raise ParameterError(f"TextGrid: time {x!r} is not finite")
    s = repr(x)
    return s[:-2] if s.endswith(".0") else s


def _str(s: str) -> str:
    return '"' + str(s).replace('"', '""') + '"'


def _check_tiling(tier: IntervalTier, k: int, lo: float, hi: float):
    """Praat's interval tier: at least one interval, each starting where the previous ends, the
    first at the tier's xmin, the last at its xmax (Praat refuses or mangles anything else)."""
    where = f"TextGrid: tier {k} ({tier.name!r})"
    if not tier.intervals:
        raise ParameterError(f"{where}: no intervals; an interval tier needs at least one (tiled() makes one)")
    t = lo
    for j, (a, b, _) in enumerate(tier.intervals, 1):
        if abs(a - t) > TOLERANCE_S:
            raise ParameterError(f"{where}, interval {j} starts at {a:g} s, not at {t:g} s "
                                 f"({'the previous interval' if j > 1 else 'the tier'} ends there); "
                                 "an interval tier must tile its domain (tiled() fills the gaps)")  # fmt: skip
        if b < a:
            raise ParameterError(f"{where}, interval {j}: xmax = {b:g} s is before xmin = {a:g} s")
        t = b
    if abs(t - hi) > TOLERANCE_S:
        raise ParameterError(f"{where}: the last interval ends at {t:g} s, the tier at {hi:g} s; an interval "
                             "tier must tile its domain (tiled() fills the gaps)")  # fmt: skip


def format_textgrid(textgrid: TextGrid) -> str:
    """The long text format of ``textgrid``, as Praat writes it (less Praat's trailing blanks).

    Interval tiers are written as they are: they must tile their domain (every tier read from a
    file does; :func:`tiled` makes one that does from intervals with gaps)."""
    if not textgrid.xmax_s > textgrid.xmin_s:
        raise ParameterError(f"TextGrid: xmax = {textgrid.xmax_s:g} s must be > xmin = {textgrid.xmin_s:g} s")
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "", f"xmin = {_num(textgrid.xmin_s)}",
             f"xmax = {_num(textgrid.xmax_s)}"]  # fmt: skip
    if not textgrid.tiers:
        return "\n".join(lines + ["tiers? <absent>"]) + "\n"
    lines += ["tiers? <exists>", f"size = {len(textgrid.tiers)}", "item []:"]
    for k, tier in enumerate(textgrid.tiers, 1):
        lo = textgrid.xmin_s if tier.xmin_s is None else tier.xmin_s
        hi = textgrid.xmax_s if tier.xmax_s is None else tier.xmax_s
        if isinstance(tier, IntervalTier):
            cls, what, items = INTERVAL_CLASS, "intervals", tier.intervals
            _check_tiling(tier, k, lo, hi)
        elif isinstance(tier, PointTier):
            cls, what, items = POINT_CLASS, "points", tier.points
        else:
            raise ParameterError(f"TextGrid: tier {k} is a {type(tier).__name__}; expected IntervalTier or PointTier")
        lines += [
            f"    item [{k}]:",
            f"        class = {_str(cls)}",
            f"        name = {_str(tier.name)}",
            f"        xmin = {_num(lo)}",
            f"        xmax = {_num(hi)}",
            f"        {what}: size = {len(items)}",
        ]
        for j, item in enumerate(items, 1):
            lines.append(f"        {what} [{j}]:")
            if cls == INTERVAL_CLASS:
                a, b, text = item
                lines += [f"            xmin = {_num(a)}", f"            xmax = {_num(b)}",
                          f"            text = {_str(text)}"]  # fmt: skip
            else:
                t, mark = item
                lines += [f"            number = {_num(t)}", f"            mark = {_str(mark)}"]
    return "\n".join(lines) + "\n"


def write_textgrid(path, textgrid: TextGrid) -> str:
    """Write ``textgrid`` in Praat's long text format, UTF-8, and return the text.

    Parameters
    ----------
    path : str, Path or None
        The file to write; None writes nothing (the text is returned all the same).
    textgrid : TextGrid
        Interval and point tiers, any number; interval tiers must tile their domain (see
        :func:`tiled`).

    Returns
    -------
    str
        The file's text; :func:`read_textgrid` of the file gives ``textgrid`` back, and Praat
        reads it (UTF-8 without a BOM, which Praat detects).
    """
    text = format_textgrid(textgrid)
    if path is not None:
        try:
            Path(path).write_text(text, encoding="utf-8")
        except OSError as exc:
            raise ParameterError(f"{path}: cannot write ({exc.strerror})") from None
    return text
