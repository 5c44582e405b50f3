"""The sorted trial keys of one compacted file, kept beside it as ``.<name>.keys``, so a
job finds which of its trials a folder holds by binary search instead of reading every
key of the folder: its cost grows with the job's keys, not with other jobs' trials.

The index is an optimisation, never a source of truth. It names the file it was built
from by the file's size and a hash of its Parquet footer (which holds every column
chunk's offsets, sizes and statistics, and the partition the file belongs to), and
carries a CRC of every block of :data:`BLOCK` keys and of its own header. A lookup
reads the file's footer, checks the header, and checks the CRC of each block it uses:
a stale index (another file, rewritten, moved to another folder) or a damaged one is
refused (``None``), the caller reads the file's key column instead, and the next
compaction rebuilds the index. A key is reported stored only when it is found in a
block whose CRC holds, so damage can make a job recompute a trial, never skip one.
``pipeline.verify`` compares every index with its file's key column in full.

Layout: one header line (``shepherding-keys-1 <crc32 of the JSON> <JSON>``, padded to a
multiple of 8 bytes), then the keys' first 8 bytes (``<u8``), their last 4 (``<u4``),
both sorted by key, then one ``<u4`` CRC per block.
"""

from __future__ import annotations

import hashlib
import json
import os
import zlib
from pathlib import Path

import numpy as np

MAGIC = "shepherding-keys-1"
BLOCK = 128  # keys per CRC: a lookup hashes at most this many keys per key it asks for


def index_path(data: Path) -> Path:
    return data.with_name(f".{data.stem}.keys")


def footer_id(data: Path) -> str:
    """``<size>:<blake2b of the Parquet footer>`` of a file (reads its last bytes only)."""
    with open(data, "rb") as handle:
        size = os.fstat(handle.fileno()).st_size
        if size < 12:
            raise ValueError("not a Parquet file")
        handle.seek(size - 8)
        tail = handle.read(8)
        length = int.from_bytes(tail[:4], "little")
        if tail[4:] != b"PAR1" or length + 12 > size:
            raise ValueError("not a Parquet file")
        handle.seek(size - 8 - length)
        footer = handle.read(length)
    return f"{size}:{hashlib.blake2b(footer, digest_size=16).hexdigest()}"


def codes(keys: list[str]) -> tuple[np.ndarray, np.ndarray] | None:
    """(first 8 bytes, last 4 bytes) of each key as integers; None unless every key is 24
    lowercase hex digits (a trial key)."""
    if keys and set(map(len, keys)) != {24}:
        return None
    joined = "".join(keys)
    try:
        raw = bytes.fromhex(joined)  # refuses anything but hex digits and whitespace
    except ValueError:
        return None
    if len(raw) != 12 * len(keys) or joined != joined.lower():  # whitespace, upper case
        return None
    both = np.frombuffer(raw, dtype=[("hi", ">u8"), ("lo", ">u4")])
    return both["hi"].astype(np.uint64), both["lo"].astype(np.uint32)


def _block_crc(hi: np.ndarray, lo: np.ndarray, start: int, block: int) -> int:
    end = start + block
    return zlib.crc32(lo[start:end].tobytes(), zlib.crc32(hi[start:end].tobytes()))


def _block_crcs(hi: np.ndarray, lo: np.ndarray) -> np.ndarray:
    return np.array([_block_crc(hi, lo, s, BLOCK) for s in range(0, len(hi), BLOCK)], np.uint32)


def write(data: Path, keys: list[str], partition: str, temp: Path) -> Path | None:
    """Build ``data``'s index from its ``keys`` (the file's trial_key column) via the
    temporary ``temp``, atomically; None (and no index) when a key is not a trial key."""
    found = codes(keys)
    if found is None:
        return None
    order = np.lexsort((found[1], found[0]))
    hi, lo = found[0][order].astype("<u8"), found[1][order].astype("<u4")
    crcs = _block_crcs(hi, lo).astype("<u4")
    header = {"file": data.name, "footer": footer_id(data), "partition": partition}
    header |= {"rows": len(keys), "block": BLOCK, "crcs": zlib.crc32(crcs.tobytes())}
    text = json.dumps(header, sort_keys=True)
    line = f"{MAGIC} {zlib.crc32(text.encode()):08x} {text}"
    line += " " * (-(len(line) + 1) % 8) + "\n"
    target = index_path(data)
    try:
        with open(temp, "wb") as handle:
            handle.write(line.encode() + hi.tobytes() + lo.tobytes() + crcs.tobytes())
        os.replace(temp, target)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise
    return target


def _open(data: Path, partition: str) -> tuple | None:
    """(keys' first 8 bytes, last 4, block CRCs, block size) of ``data``'s index,
    memory-mapped, when its header and CRC table hold and it names ``data`` as it is
    now, in ``partition``; else None."""
    try:
        with open(index_path(data), "rb") as handle:
            line = handle.readline(1 << 16)
            size = os.fstat(handle.fileno()).st_size
        magic, crc, text = line.decode().split(" ", 2)
        if magic != MAGIC or int(crc, 16) != zlib.crc32(text.rstrip().encode()):
            return None
        header = json.loads(text)
        n, block = header["rows"], header["block"]
        if header["file"] != data.name or header["partition"] != partition:
            return None
        if size != len(line) + 12 * n + 4 * -(-n // block) or header["footer"] != footer_id(data):
            return None
    except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError):
        return None
    if n == 0:
        return np.zeros(0, "<u8"), np.zeros(0, "<u4"), np.zeros(0, "<u4"), block
    raw = np.asarray(np.memmap(index_path(data), np.uint8, "r"))  # plain views: quick slices
    hi = raw[len(line) : len(line) + 8 * n].view("<u8")
    lo = raw[len(line) + 8 * n : len(line) + 12 * n].view("<u4")
    crcs = raw[len(line) + 12 * n :].view("<u4")
    if zlib.crc32(crcs.tobytes()) != header["crcs"]:
        return None
    return hi, lo, crcs, block


def lookup(data: Path, partition: str, wanted: tuple[np.ndarray, np.ndarray]) -> np.ndarray | None:
    """Which of ``wanted`` (from :func:`codes`) ``data`` holds, by its index; None when
    the index is missing, stale, damaged or of another folder."""
    index = _open(data, partition)
    if index is None:
        return None
    hi, lo, crcs, block = index
    n = len(hi)
    if n == 0:
        return np.zeros(len(wanted[0]), bool)
    first = np.searchsorted(hi, wanted[0], "left")
    last = np.searchsorted(hi, wanted[0], "right")
    at = np.minimum(first, n - 1)
    found = (first < last) & (lo[at] == wanted[1])
    used = set((at // block).tolist())
    for i in np.flatnonzero(last - first > 1):  # keys sharing their first 8 bytes
        found[i] = bool((lo[first[i] : last[i]] == wanted[1][i]).any())
        used |= set(range(first[i] // block, (last[i] - 1) // block + 1))
    if any(_block_crc(hi, lo, b * block, block) != crcs[b] for b in used):
        return None
    return found


def valid(data: Path, partition: str) -> bool:
    """Whether ``data``'s index names it as it is now and every block's CRC holds."""
    index = _open(data, partition)
    if index is None:
        return False
    hi, lo, crcs, block = index
    return all(_block_crc(hi, lo, s, block) == crcs[s // block] for s in range(0, len(hi), block))


def matches(data: Path, partition: str, keys: list[str]) -> bool:
    """Whether ``data``'s index is valid in full and holds exactly ``keys`` (the file's
    trial_key column): what ``pipeline.verify`` checks."""
    index, found = _open(data, partition), codes(keys)
    if index is None or found is None or not valid(data, partition):
        return False
    order = np.lexsort((found[1], found[0]))
    return np.array_equal(index[0], found[0][order]) and np.array_equal(index[1], found[1][order])
