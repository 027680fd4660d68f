"""Articulation from a phone alignment: a TextGrid's phone tier as an articulation score.

A forced aligner (Montreal Forced Aligner, McAuliffe et al. 2017, Proc. Interspeech 498-502; the
Penn Phonetics Lab Forced Aligner, Yuan & Liberman 2008, J. Acoust. Soc. Am. 123(5) 3878) writes
a Praat TextGrid with a tier of phones, in ARPAbet (the CMU Pronouncing Dictionary's phone set,
stress digit on vowels: AA1, IY0) or, with MFA's IPA models, in IPA.  :func:`score_from_textgrid`
turns that tier into the run configuration's articulation score::

    vowel        = [[t_s, "preset"], ...]       # Story (2008) male vowel presets
    constriction = [{"place": "labial" | "alveolar" | "velar",
                     "closing_s": ..., "release_s": ..., "area_m2": 0.0}, ...]

Semantics
---------
* A vowel interval [xmin, xmax] gives two breakpoints, [xmin, V] and [xmax, V]: the vowel
  substrate holds V's target over the interval and moves from one target to the next across
  whatever lies between (consonants, silence).  Equal consecutive targets are kept.  The
  configuration wants the times to increase, so where two vowels abut, the second one's first
  breakpoint is put :data:`STEP_S` (1 ms) after the boundary: the target changes there as
  abruptly as a score can say (the configuration's [articulation] transition and time
  constant shape the move); and a breakpoint that would repeat the previous target at or
  before the previous time is dropped (two abutting equal vowels, a vowel shorter than 1 ms).
* A stop interval gives one full closure (``area_m2`` 0) with closing_s = xmin and
  release_s = xmax.  That is right for a hand-labelled closure interval.  Forced aligners
  (Montreal Forced Aligner, P2FA) usually keep the burst and the aspiration inside the stop's
  interval and start the vowel at the voicing onset: for an aspirated stop the release is then
  late by about its VOT, and a closure label of your own (or a shifted score,
  ``articulation.shift_s``) is the better input.  Voiced and voiceless stops of one place (P/B, T/D, K/G) give the same
  constriction: voicing is the larynx's business here (the EMG drives the glottis), not the
  tract's.
* /h/ (HH, h) and the glottal stop give no constriction either: the larynx makes them, and the
  vowel substrate runs on through them.  Silence ("", sil, sp, spn, <eps>, ...) gives nothing.
* Every other label is an error until a table maps it (``table=``: a CSV of label, kind,
  preset_or_place, or a dict); a fricative or nasal the tract cannot make yet is best mapped
  to kind "none", which lets the vowel substrate run through it.

The label table
---------------
Stress digits (0, 1, 2) after an ARPAbet label are stripped, and so are IPA stress and length
marks (ˈ ˌ ː ˑ) and tie bars; ARPAbet is matched in either case (aa1 = AA1 = AA); silence labels
in any case.  The presets are the Story (2008) male vowels (``tract.area.available()``):

=====================  ======  ==========================================================
label (ARPAbet / IPA)  preset  why
=====================  ======  ==========================================================
IY / i                 i
IH / ɪ                 ih
EY / e, eɪ, ej         e       EY is the diphthong [eɪ]: its first target
EH / ɛ                 eh
AE / æ                 ae
AA / ɑ, a              aa      IPA [a] (no English monophthong; the onset of [aɪ], [aʊ]):
                               the open unrounded preset nearest it
AY / aɪ, aj            aa      diphthong: its first target [a]
AW / aʊ, aw            aa      diphthong: its first target [a]
AH / ʌ, ə              ah      ARPAbet AH is both [ʌ] (AH1) and schwa (AH0)
ER / ɝ, ɚ, ɜ           ah      Story (2008) has no rhotic vowel; by Hillenbrand et al.
                               (1995, JASA 97(5) 3099, Table V, men) [ɝ] is F1/F2 =
                               474/1379 Hz, nearest [ʌ] 623/1200 (233 Hz away; [ʊ]
                               469/1122 is 257 Hz away).  Its low F3 needs a constriction
                               no preset has.  (story1996_male_er is another speaker's
                               tract, which a score cannot mix with Story 2008's.)
AO / ɔ, ɒ              ao
OY / ɔɪ, ɔj            ao      diphthong: its first target [ɔ]
OW / o, oʊ, ow         o       OW is the diphthong [oʊ]: its first target
UH / ʊ                 uh
UW / u                 u
=====================  ======  ==========================================================

=======================================  ========  ============================================
label (ARPAbet / IPA)                    stop at   note
=======================================  ========  ============================================
P, B / p, pʰ, b                          labial    aspiration and voicing: the larynx's
T, D / t, tʰ, d                          alveolar
K, G / k, kʰ, ɡ, g, c, cʰ, ɟ             velar     c, ɟ: MFA's fronted /k ɡ/ before front
                                                   vowels, nearest of the three places
HH / h, ʔ                                none      the larynx makes them
"", sil, sp, spn, <eps>, <sil>, pau, h#  none      silence (pau: Festival; h#: TIMIT)
=======================================  ========  ============================================

The same table is shipped as ``phones.csv`` beside this module (a template for ``table=``).
"""

from __future__ import annotations

import csv
import itertools
from collections.abc import Mapping
from pathlib import Path

import corpora
import corpora.files

from ..exceptions import InputError, translated
from ..measures.phonetable import KINDS, LABELS, NONE, SILENCE, STOP, VOWEL, VOWEL_PRESETS, lookup  # noqa: F401
from .config import MAX_DURATION_S, shown

PLACES = ("labial", "alveolar", "velar")
TIER_NAMES = ("phones", "phone")
#: where two vowels abut: the second's first breakpoint this long after the boundary (s)
STEP_S = 1e-3
TABLE_CSV = Path(__file__).resolve().parent / "phones.csv"
TABLE_COLUMNS = ("label", "kind", "preset_or_place")
#: the largest label table read (bytes; the built-in one is 2 kB)
MAX_TABLE_BYTES = 1_000_000
#: a phone tier may hold at most PHONE_ALLOWANCE + MAX_PHONE_RATE_HZ x the run's duration
#: intervals (speech has 10-15 phones a second; 100 a second is 10 ms a phone, a forced aligner's
#: frame): a score's cost grows with its breakpoints, so it is bounded by the run it drives
PHONE_ALLOWANCE = 1000
MAX_PHONE_RATE_HZ = 100


def _checked_entry(kind, target, where: str) -> tuple[str, str]:
    """One table entry, validated: ``where`` names it (file and row, or dict key) in the error."""
    kind = str(kind).strip().lower()
    target = "" if target is None else str(target).strip()
    if kind not in KINDS:
        raise InputError(f"{where}: kind {kind!r}; allowed: {', '.join(KINDS)}")
    if kind == VOWEL and target not in VOWEL_PRESETS:
        raise InputError(f"{where}: vowel preset {target!r}; allowed: {', '.join(VOWEL_PRESETS)} "
                         "(the Story 2008 male vowels)")  # fmt: skip
    if kind == STOP and target not in PLACES:
        raise InputError(f"{where}: stop place {target!r}; allowed: {', '.join(PLACES)}")
    if kind == NONE and target:
        raise InputError(f"{where}: kind 'none' takes no preset or place (got {target!r}); leave the column empty")
    return kind, target


def read_table(path) -> dict[str, tuple[str, str]]:
    """A label table from a CSV file at ``path``: rows label,kind,preset_or_place (UTF-8), an
    optional header row naming those columns, ``#`` comment lines and blank lines skipped; kind
    "none" may leave the third column out; the header, if any, is the first row that is not a
    comment.  Returns {label: (kind, preset or place)}."""
    path = Path(path)
    name = shown(path)
    try:
        text = corpora.files.read_capped(path, max_bytes=MAX_TABLE_BYTES, what="label table").decode("utf-8-sig")
    except corpora.ParameterError as exc:
        raise InputError(str(exc).replace(str(path), name, 1)) from None
    except UnicodeDecodeError:
        raise InputError(f"{name}: a label table must be UTF-8 text") from None
    except ValueError:  # a NUL byte in the name
        raise InputError(f"{name}: cannot read the label table (a NUL byte in its name)") from None
    if "\0" in text:
        raise InputError(f"{name}: holds NUL bytes (binary content); a label table must be UTF-8 text")
    path = name  # the messages below name the file as shown
    out, first = {}, True
    rows = csv.reader(text.splitlines())
    for n in itertools.count(1):
        try:
            row = next(rows)
        except StopIteration:
            break
        except csv.Error as exc:
            raise InputError(f"{path}, row {n}: not a CSV row ({exc})") from None
        if not row or (len(row) == 1 and not row[0].strip()) or row[0].lstrip().startswith("#"):
            continue
        fields = [f.strip() for f in row]
        header, first = first and tuple(f.lower() for f in fields) == TABLE_COLUMNS, False
        if header:
            continue
        if len(fields) not in (2, 3):
            raise InputError(f"{path}, row {n}: {len(fields)} fields; expected label,kind,preset_or_place")
        label, kind, target = (fields + [""])[:3]
        out[label] = _checked_entry(kind, target, f"{path}, row {n} (label {label!r})")
    if not out:
        raise InputError(f"{path}: the label table maps no label (rows label,kind,preset_or_place; phones.csv beside "
                         f"synth/scenario/phones.py is a template)")  # fmt: skip
    return out


def table_from(table) -> dict[str, tuple[str, str]]:
    """The built-in :data:`LABELS` overridden and extended by ``table``: None (the built-in
    table alone), the path of a CSV (:func:`read_table`) or a dict {label: (kind, preset or
    place)}."""
    if table is None:
        return dict(LABELS)
    if isinstance(table, (str, Path)):
        user = read_table(table)
    elif isinstance(table, Mapping):
        user = {}
        for label, entry in table.items():
            where = f"table[{label!r}]"
            if isinstance(entry, str) or not hasattr(entry, "__len__") or len(entry) not in (1, 2):
                raise InputError(f"{where} = {entry!r}: expected (kind, preset_or_place), e.g. ('vowel', 'aa'), "
                                 "('stop', 'labial') or ('none', '')")  # fmt: skip
            user[str(label).strip()] = _checked_entry(*(tuple(entry) + ("",))[:2], where)
    else:
        raise InputError(f"table = {table!r}: expected None, the path of a CSV or a dict {{label: (kind, target)}}")
    return {**LABELS, **user}


def phone_tier(grid: corpora.TextGrid, path, tier: str | None = None) -> corpora.IntervalTier:
    """The phone tier of ``grid`` (read from ``path``, which the errors name): the tier called
    ``tier`` (exactly, else ignoring case); with None, the interval tier called "phones" or
    "phone" (any case), else the only interval tier."""
    names = [t.name for t in grid.tiers]
    listed = ", ".join(repr(n) for n in names) or "none"
    if tier is not None:
        found = [t for t in grid.tiers if t.name == tier] or [t for t in grid.tiers if t.name.lower() == tier.lower()]
        if not found:
            raise InputError(f"{path}: no tier named {tier!r}; its tiers: {listed}")
        if not isinstance(found[0], corpora.IntervalTier):
            raise InputError(f"{path}: tier {tier!r} is a point tier; phones need an interval tier")
        return found[0]
    intervals = [t for t in grid.tiers if isinstance(t, corpora.IntervalTier)]
    named = [t for t in intervals if t.name.lower() in TIER_NAMES]
    if len(named) == 1:
        return named[0]
    if len(named) > 1:
        raise InputError(f"{path}: {len(named)} interval tiers are named 'phones'/'phone' ({listed}); "
                         "choose one with tier=")  # fmt: skip
    if len(intervals) == 1:
        return intervals[0]
    raise InputError(f"{path}: no interval tier named 'phones' or 'phone' and {len(intervals)} interval tiers "
                     f"to choose from (its tiers: {listed}); name the phone tier with tier=")  # fmt: skip


def increasing(breakpoints, step_s: float = STEP_S) -> list:
    """Vowel ``breakpoints`` [[t_s, preset], ...] in time order with strictly increasing times:
    a breakpoint at or before the previous one's time moves to ``step_s`` after it, or is
    dropped when it repeats the previous preset."""
    out = []
    for t, v in breakpoints:
        if out and t <= out[-1][0]:
            if v == out[-1][1]:
                continue
            t = out[-1][0] + step_s
        out.append([t, v])
    return out


def _unknown(path, tier_name, j, a, b, label) -> InputError:
    return InputError(
        f"{path}: tier {tier_name!r}, interval {j} ({a:g}-{b:g} s): unknown label {label!r}. The built-in table "
        "(synth.scenario.phones.LABELS) knows the ARPAbet vowels (stress digits stripped), P B T D K G HH, their "
        "IPA equivalents and silence (\"\", sil, sp, spn, <eps>). Map the label with table=: the path of a CSV "
        f"of rows label,kind,preset_or_place (kind vowel, stop or none; a preset of {', '.join(VOWEL_PRESETS)}; "
        f"a place of {', '.join(PLACES)}), e.g. the row \"{label},none,\" to let the vowel substrate run "
        f"through it, or a dict {{{label!r}: ('none', '')}}")  # fmt: skip


def max_intervals(duration_s: float) -> int:
    """The most intervals a phone tier may hold for a run of ``duration_s``."""
    return PHONE_ALLOWANCE + int(MAX_PHONE_RATE_HZ * duration_s)


def score_from_tier(tier: corpora.IntervalTier, table: Mapping = LABELS, path="TextGrid",
                    duration_s: float | None = None) -> dict:  # fmt: skip
    """The articulation score of an interval ``tier`` under a label ``table`` (the module's
    semantics; ``path`` names the file in the errors): {"vowel": [[t_s, preset], ...],
    "constriction": [{place, closing_s, release_s, area_m2}, ...], "phones": [(xmin_s, xmax_s,
    label, kind), ...]}.  With ``duration_s`` (the run's), a tier of more than
    :func:`max_intervals` intervals is refused.  The vowels' and stops' times must lie in
    [0, MAX_DURATION_S] s (the run's clock)."""
    if duration_s is not None and len(tier.intervals) > max_intervals(duration_s):
        raise InputError(f"{path}: tier {tier.name!r} has {len(tier.intervals)} intervals, over the limit of "
                         f"{max_intervals(duration_s)} for a run of {duration_s:g} s ({PHONE_ALLOWANCE} and "
                         f"{MAX_PHONE_RATE_HZ} a second of the run, 10 ms a phone); cut the TextGrid to the run")
    vowel, constriction, phones = [], [], []
    for j, (a, b, label) in enumerate(tier.intervals, 1):
        entry = lookup(label, table)
        if entry is None:
            raise _unknown(path, tier.name, j, a, b, label)
        kind, target = entry
        phones.append((a, b, label, kind))
        if kind != NONE and not (0.0 <= a and b <= MAX_DURATION_S):
            raise InputError(f"{path}: tier {tier.name!r}, interval {j} ({a:g}-{b:g} s): the {kind} {label!r} lies "
                             f"outside the allowed range [0, {MAX_DURATION_S:g}] s of a score's times (the run's "
                             f"clock)")  # fmt: skip
        if kind == VOWEL:
            vowel += [[a, target], [b, target]]
        elif kind == STOP:
            if not b > a:
                raise InputError(f"{path}: tier {tier.name!r}, interval {j} ({a:g}-{b:g} s): the stop {label!r} "
                                 "has no duration; its closure needs release_s > closing_s")  # fmt: skip
            constriction.append({"place": target, "closing_s": a, "release_s": b, "area_m2": 0.0})
    if not vowel:
        labels = ", ".join(map(repr, sorted({label for _, _, label, _ in phones}))) or "none"
        raise InputError(f"{path}: tier {tier.name!r} holds no vowel (labels: {labels}); a score needs at least "
                         "one vowel target for the substrate")  # fmt: skip
    vowel = increasing(vowel)
    if vowel[-1][0] > MAX_DURATION_S:
        raise InputError(f"{path}: tier {tier.name!r}: its abutting vowels put the last vowel breakpoint at "
                         f"{vowel[-1][0]:g} s ({STEP_S:g} s after each boundary), after the allowed {MAX_DURATION_S:g} s")
    return {"vowel": vowel, "constriction": constriction, "phones": phones}


def score_from_textgrid(path, *, tier: str | None = None, table=None, duration_s: float | None = None) -> dict:
    """The articulation score of a TextGrid's phone tier, in the run configuration's format.

    Parameters
    ----------
    path : str or Path
        A Praat TextGrid (long or short text format, UTF-8 or UTF-16), e.g. a forced aligner's.
    tier : str, optional
        The phone tier's name (:func:`phone_tier`).
    table : str, Path or dict, optional
        Labels to add to or override in the built-in table :data:`LABELS` (:func:`table_from`):
        the path of a CSV of rows label,kind,preset_or_place (kind "vowel", "stop" or "none"; a
        preset of :data:`VOWEL_PRESETS`; a place of :data:`PLACES`) or a dict.
    duration_s : float, optional
        The run's duration: a phone tier of more than :func:`max_intervals` intervals is refused.

    Returns
    -------
    dict
        :func:`score_from_tier`'s score, its times the TextGrid's own (s).

    Raises
    ------
    InputError
        For a file that is not a TextGrid, no phone tier to be found, a label that neither the
        built-in table nor the user's maps (the message names the tier, the interval's index and
        times and the label, and says how to map it), a bad table, a tier with no vowel, too
        many intervals for ``duration_s``, or a vowel or stop outside [0, 3600] s.
    """
    labels = table_from(table)
    with translated():
        grid = corpora.read_textgrid(path)
    name = shown(path)
    return score_from_tier(phone_tier(grid, name, tier), labels, name, duration_s)
