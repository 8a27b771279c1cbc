"""Recordings of the Ferraris protocol as the imucal project stores them.

CSV with ``acc_x..acc_z``, ``gyr_x..gyr_z`` and a sample counter (``n_samples``
or ``samples``), optionally a ``part`` column naming the section
(``x_p, x_a, ..., z_rot``). A ``<name>_list.json`` beside a continuous session
gives each section's sample range (``{"x_p": {"start": 540, "end": 1271}, ...}``);
it is returned in ``source["sections"]``. The files have no time column: give
``rate`` (Hz) for time. Units: the csv says none; they are decided as for any
CSV (``acc`` norm about 9.8: m/s^2; large rates: deg/s; integer values: counts)
unless given.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from imukit.io.csv import DEFAULT_CHUNK_ROWS, Progress, iter_csv
from imukit.io.errors import ReadError
from imukit.io.recording import Recording


def read_sections(path: str | os.PathLike[str]) -> dict[str, tuple[int, int]]:
    """An imucal section list: name -> (start, end) sample range, end exclusive.

    Raises
    ------
    ReadError
        The file cannot be read or is not ``{name: {"start": s, "end": e}, ...}``.
    """
    p = Path(path)
    try:
        raw = json.loads(p.read_text(encoding="utf-8"))
        return {str(k): (int(v["start"]), int(v["end"])) for k, v in raw.items()}
    except OSError as exc:
        raise ReadError(p, f"cannot be read: {exc.strerror or exc}") from None
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise ReadError(p, f"is not a section list {{name: {{start, end}}}}: {exc}") from None


def sections(csv: Path) -> dict[str, tuple[int, int]] | None:
    """The section list beside ``csv`` (``<stem>_list.json``), or None."""
    cand = csv.with_name(f"{csv.stem}_list.json")
    if not cand.is_file():
        return None
    return read_sections(cand)


def looks_like(header: str) -> bool:
    """True for an imucal-style header (acc_x ... gyr_x ...)."""
    h = header.lower()
    return "acc_x" in h and "gyr_x" in h


def iter_imucal(
    path: str | os.PathLike[str],
    *,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    progress: Progress | None = None,
    **options: Any,
) -> Iterator[Recording]:
    """Read an imucal/Ferraris session CSV in chunks; sections in ``source["sections"]``."""
    p = Path(path)
    secs = sections(p)
    extra = {"sections": secs} if secs is not None else {}
    yield from iter_csv(
        p,
        chunk_rows=chunk_rows,
        progress=progress,
        format_name="imucal",
        extra_source=extra,
        **options,
    )
