"""File writing that never leaves a half-written artifact behind.

Every artifact is written under a temporary name beside its target and renamed into place when complete, so
a process killed mid-write (SIGKILL, OOM, power) leaves the old file or none, plus a hidden temporary file
that ``remove_partials`` clears when the next run starts in that folder.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from semmap.errors import InputError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: Temporary files of unfinished writes are named ``.NAME.<anything>.tmp<suffix>`` beside their target.
PARTIAL_GLOB = ".*.tmp*"


def partial_path(path: str | Path) -> Path:
    """The temporary name beside ``path`` for a file that is written over a long time (a recording stream)
    and renamed into place when complete; ``remove_partials`` recognises it."""
    path = Path(path)
    return path.with_name(f".{path.name}.partial.tmp{path.suffix}")


def remove_partials(folder: str | Path) -> list[Path]:
    """Delete what killed writers left in ``folder`` (their temporary files, never a finished artifact)."""
    removed = [p for p in Path(folder).glob(PARTIAL_GLOB) if p.is_file()]
    for p in removed:
        p.unlink(missing_ok=True)
    return removed


def atomic_write(path: str | Path, write: Callable[[str], None]) -> Path:
    """Run ``write(tmp)`` on a temporary name beside ``path`` (same extension), then rename it into place.

    A reader (or a crash) sees either the old file or the complete new one, never a partial file. The file
    gets the usual permissions (0666 less the umask), not ``mkstemp``'s private 0600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see ``atomic_write``)."""
    def write(tmp: str) -> None:
        with open(tmp, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())

    return atomic_write(path, write)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (see ``atomic_write``)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def write_numbers(path: str | Path, numbers: dict[str, float], **provenance) -> Path:
    """Write a small fitted model's ``numbers`` and how they were fitted (``provenance``) as JSON, atomically."""
    return atomic_write_text(path, json.dumps({**numbers, "provenance": provenance}, indent=2))


def read_numbers(path: str | Path, names: tuple[str, ...], what: str) -> dict[str, float]:
    """The numbers ``names`` of a JSON file written by ``write_numbers``; InputError naming the file and the field
    when the file is not ``what``."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError) as err:
        raise InputError(f"cannot read {what} ({err})", path=path) from None
    try:
        return {name: float(doc[name]) for name in names}
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(f"missing or non-numeric {what} value ({err})", field=str(err), path=path) from None
