"""Sound-file EMG (WAV, RF64; AIFF and FLAC recognised): read from the file's bytes with
libsndfile, write, and the checks of a file cut short.

WAV (RIFF, RIFX, RF64), AIFF/AIFC and FLAC declare their length: WAV the size of its data chunk
(RF64 in its ds64 chunk), AIFF the frame count of its COMM chunk, FLAC the total of its
STREAMINFO block.  A RIFF or data size of 0 or 0xFFFFFFFF marks a streamed recording (written
before its length was known): it declares nothing, and is read as far as it goes.  The checks
read headers only and return None where they do not recognise a file.
"""

from __future__ import annotations

import io
import struct
from dataclasses import dataclass
from pathlib import Path

from ..emg import EmgRecording, check_duration, check_size
from ..errors import ParameterError, one_line

EXTENSIONS = ("wav",)

#: size fields of a streamed WAV (length unknown when the header was written)
STREAMED = (0, 0xFFFFFFFF, 0xFFFFFFFFFFFFFFFF)
#: WAVE format tags whose frames are all block_align bytes: PCM, IEEE float, A-law, mu-law
_FIXED_FRAME_TAGS = (1, 3, 6, 7)
_MAX_CHUNKS = 10_000


@dataclass(frozen=True)
class Declared:
    """What a sound file's header declares.

    container: "WAV", "RF64", "AIFF" or "FLAC"; frames: declared frame count (None if the header
    gives none); data_bytes: declared bytes of sample data (None if unknown); missing_bytes:
    declared data bytes beyond the end of the file; present_frames: whole frames in the file,
    where the frame size is fixed (else None).
    """

    container: str
    frames: int | None
    data_bytes: int | None
    missing_bytes: int
    present_frames: int | None


def sound(data: bytes) -> Declared | None:
    """The length a WAV, RF64, AIFF or FLAC header declares; None if streamed or unrecognised."""
    head = data[:12]
    if len(head) < 12:
        return None
    if head[:4] in (b"RIFF", b"RIFX", b"RF64") and head[8:12] == b"WAVE":
        return _riff(data, head)
    if head[:4] == b"FORM" and head[8:12] in (b"AIFF", b"AIFC"):
        return _aiff(data, head)
    if head[:4] == b"fLaC":
        return _flac(data)
    return None


def _iff_chunks(data: bytes, end: str):
    """(offset, id, declared size) of each chunk of an IFF-style file's bytes ``data``
    (RIFF/RIFX/RF64, AIFF/AIFC: ``end`` the byte order) after its 12-byte header, in file order,
    as long as a whole chunk header fits (at most _MAX_CHUNKS)."""
    pos = 12
    for _ in range(_MAX_CHUNKS):
        if pos + 8 > len(data):
            return
        csize = struct.unpack(end + "I", data[pos + 4 : pos + 8])[0]
        yield pos, data[pos : pos + 4], csize
        pos += 8 + csize + (csize & 1)


def _riff(data: bytes, head: bytes) -> Declared | None:
    end = ">" if head[:4] == b"RIFX" else "<"
    rf64 = head[:4] == b"RF64"
    if not rf64 and struct.unpack(end + "I", head[4:8])[0] in STREAMED:
        return None
    fmt = fact = ds64_data = None
    for pos, cid, csize in _iff_chunks(data, end):
        body = pos + 8
        if cid == b"data":
            if rf64 and csize == 0xFFFFFFFF:
                csize = ds64_data
            if csize is None or csize in STREAMED or fmt is None:
                return None
            tag, block = fmt
            present = max(0, len(data) - body)
            missing = max(0, csize - present)
            if tag in _FIXED_FRAME_TAGS and block > 0:
                return Declared("RF64" if rf64 else "WAV", csize // block, csize, missing, min(present, csize) // block)
            return Declared("RF64" if rf64 else "WAV", fact, csize, missing, None)
        if cid in (b"fmt ", b"fact", b"ds64"):
            chunk = data[body : body + min(csize, 64)]
            if cid == b"fmt " and len(chunk) >= 16:
                tag, _channels, _rate, _byte_rate, block = struct.unpack(end + "HHIIH", chunk[:14])
                if tag == 0xFFFE and len(chunk) >= 26:  # WAVE_FORMAT_EXTENSIBLE: the sub-format's tag
                    tag = struct.unpack(end + "H", chunk[24:26])[0]
                fmt = (tag, block)
            elif cid == b"fact" and len(chunk) >= 4:
                fact = struct.unpack(end + "I", chunk[:4])[0]
            elif cid == b"ds64" and len(chunk) >= 16:
                ds64_data = struct.unpack("<Q", chunk[8:16])[0]
    return None


def zero_data_size(data: bytes) -> int | None:
    """The offset of a RIFF/RIFX WAV's data chunk size field if it is 0 (a streamed recording;
    libsndfile would read no samples from it), else None."""
    head = data[:12]
    if len(head) < 12 or head[:4] not in (b"RIFF", b"RIFX") or head[8:12] != b"WAVE":
        return None
    for pos, cid, csize in _iff_chunks(data, ">" if head[:4] == b"RIFX" else "<"):
        if cid == b"data":
            return pos + 4 if csize == 0 else None
    return None


def _aiff(data: bytes, head: bytes) -> Declared | None:
    if struct.unpack(">I", head[4:8])[0] in STREAMED:
        return None
    frames = data_bytes = None
    missing = 0
    for pos, cid, csize in _iff_chunks(data, ">"):
        if cid == b"COMM":
            comm = data[pos + 8 : pos + 16]
            if len(comm) >= 6:
                frames = struct.unpack(">I", comm[2:6])[0]
        elif cid == b"SSND" and csize >= 8:
            data_bytes = csize - 8
            missing = max(0, pos + 8 + csize - len(data))
    if frames is None:
        return None
    return Declared("AIFF", frames, data_bytes, missing, None)


def _flac(data: bytes) -> Declared | None:
    block = data[4 : 4 + 4 + 34]
    if len(block) < 38 or block[0] & 0x7F != 0:  # the first metadata block must be STREAMINFO
        return None
    total = int.from_bytes(block[4 + 10 : 4 + 18], "big") & ((1 << 36) - 1)
    return Declared("FLAC", total or None, None, 0, None)


def read(blob: bytes, path: Path, rate, max_values=None, max_duration_s=None) -> EmgRecording:
    """The recording of a WAV file's bytes ``blob`` (libsndfile, from memory), refused where its
    header declares more than the file holds."""
    import soundfile as sf

    declared = sound(blob)
    zero = zero_data_size(blob)
    if max_values is not None or max_duration_s is not None:
        _check_sound_size(blob, path, declared, zero, max_values, max_duration_s)
    if zero is not None:  # streamed, data size 0: libsndfile reads to the end only for 0xFFFFFFFF
        blob = bytearray(blob)
        blob[zero : zero + 4] = b"\xff\xff\xff\xff"
    try:
        data, sr = sf.read(io.BytesIO(blob), dtype="float64", always_2d=True)
    except Exception as exc:  # noqa: BLE001 -- any failure of libsndfile on this file means the file is bad
        if declared is not None and declared.missing_bytes:
            _cut_sound(path, declared, declared.present_frames)
        raise ParameterError(f"{path}: not a readable WAV file ({one_line(exc)})") from None
    if declared is not None:
        _cut_sound(path, declared, data.shape[0])
    if rate is not None and abs(rate - sr) > 1e-6 * sr:
        raise ParameterError(f"{path}: a sample rate of {rate} Hz was given but the WAV header says {sr} Hz")
    if data.shape[0] == 0:
        raise ParameterError(f"{path}: the WAV file holds no samples")
    return EmgRecording(data, tuple(f"channel {i + 1}" for i in range(data.shape[1])), float(sr), 0.0, str(path))


#: bytes a sample of each libsndfile subtype takes at least (the others: 1, the least)
_SUBTYPE_BYTES = {"PCM_16": 2, "PCM_24": 3, "PCM_32": 4, "FLOAT": 4, "DOUBLE": 8}


def _check_sound_size(blob, path, declared, zero, limit, max_duration_s=None) -> None:
    """Refuse a sound file of more than ``limit`` values (frames x channels) before its samples
    are read: the frames its header declares, or, for a streamed file (length unknown when its
    header was written), the most its size can hold."""
    import soundfile as sf

    try:
        info = sf.info(io.BytesIO(blob))
    except Exception:  # noqa: BLE001 - not readable: the reader names the problem
        return
    frames, how = info.frames, ""
    if declared is not None and declared.frames:
        frames = declared.frames
    elif zero is not None or info.format in ("WAV", "WAVEX", "RF64"):  # streamed: at most what its bytes hold
        width = _SUBTYPE_BYTES.get(info.subtype, 1)
        frames = max(frames, len(blob) // (width * max(1, info.channels)))
        how = "the file size (a streamed file declares no length)"
    check_size(path, int(frames), int(info.channels), float(info.samplerate), limit, estimated=how)
    check_duration(path, int(frames), float(info.samplerate), max_duration_s, estimated=how)


def _cut_sound(path, declared, present) -> None:
    """ParameterError if a sound file holds less than its header declares (libsndfile reads a cut
    file as far as it goes, without a word): ``present`` frames were read (None: unknown)."""
    short = declared.frames is not None and present is not None and present < declared.frames
    if not (declared.missing_bytes or short):
        return
    if declared.frames is None:
        what = (f"its header declares {declared.data_bytes} data bytes, "
                f"{declared.data_bytes - declared.missing_bytes} are present")  # fmt: skip
    else:
        what = f"its header declares {declared.frames} frames"
        if present is not None:
            what += f", {present} are present"
        if declared.missing_bytes and declared.data_bytes is not None:
            what += f" ({declared.missing_bytes} of its {declared.data_bytes} data bytes are missing)"
    raise ParameterError(f"{path}: the {declared.container} file is cut short: {what}")


def write_recording(path: Path, rec: EmgRecording, *, wav_subtype: str = "FLOAT") -> None:
    """The channels as a WAV file (the channel names are lost)."""
    import soundfile as sf

    sf.write(str(path), rec.data, int(round(rec.sr_Hz)), subtype=wav_subtype)
