"""ULog files written by pyulog's own writer (``ULog.write_ulog``), never by hand.

A test takes a real log (PX4's sample log), changes or removes topics in pyulog's
parsed form and lets pyulog write it again: the bytes are the real writer's.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def rewrite_ulog(
    source: Path,
    target: Path,
    *,
    replace: Mapping[tuple[str, int], Mapping[str, np.ndarray]] | None = None,
    drop: tuple[str, ...] = (),
) -> None:
    """Write ``source`` again to ``target`` with pyulog, ``drop`` topics removed and
    the data of ``replace``'s (topic, instance) sets given new fields (every field of
    the set, the same length; those not given are the first sample's value repeated).
    """
    from pyulog import ULog  # type: ignore[import-untyped]

    log: Any = ULog(str(source))
    for (topic, instance), fields in (replace or {}).items():
        d = next(x for x in log.data_list if x.name == topic and x.multi_id == instance)
        n = len(next(iter(fields.values())))
        d.data = {
            k: np.asarray(fields[k], dtype=v.dtype) if k in fields else np.resize(v[:1], n)
            for k, v in d.data.items()
        }
    log.data_list[:] = [x for x in log.data_list if x.name not in drop]
    log.write_ulog(str(target))
