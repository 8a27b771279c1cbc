"""Reading and writing recordings: ``imukit.io.read(path, format=None)`` -> :class:`Recording`.

Formats (:data:`FORMATS`): delimited text with detected columns, delimiter and
units (``csv``), EuRoC/TUM-VI ``imu0/data.csv`` (``euroc``), the two-file ASCII
layout of the hand-held method (``imu_tk``), Ferraris-protocol sessions as imucal
stores them (``imucal``), ROS 1/2 bags (``rosbag``, optional extra ``ros``) and
PX4 ULog (``ulog``, optional extra ``px4``). :func:`iter_chunks` streams any of them
in bounded memory; :class:`CsvWriter` / :func:`write_csv` write CSV with units in
the header.

Beside the recordings: known-input tables, :func:`read_pairs` / :func:`write_pairs`
(``in_x,in_y,in_z,out_1..out_N[,condition]``, for ``imukit calibrate pairs``) and
:func:`read_plan` (``in_x,in_y,in_z[,samples]``, for ``imukit plan``); and
:func:`read_field_recording` (``t,ax,ay,az[,gx,gy,gz]`` or any format above, for
the field calibration).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from imukit._lazy import Member, lazy_members

if TYPE_CHECKING:
    from imukit.io.csv import (
        CsvWriter,
        Pairs,
        Plan,
        read_pairs,
        read_plan,
        write_csv,
        write_pairs,
    )
    from imukit.io.errors import ReadError
    from imukit.io.field import FieldRecording, read_field_recording
    from imukit.io.recording import Recording
    from imukit.io.streaming import (
        DEFAULT_CHUNK_ROWS,
        FORMATS,
        detect_format,
        iter_chunks,
        read,
    )

# Loaded on first use: a command that reads one layout (``imukit calibrate field``
# reads ``t,ax,ay,...`` directly) does not pay for every reader.
_LAZY: dict[str, Member] = {
    **dict.fromkeys(
        ("CsvWriter", "Pairs", "Plan", "read_pairs", "read_plan", "write_csv", "write_pairs"),
        "imukit.io.csv",
    ),
    "ReadError": "imukit.io.errors",
    **dict.fromkeys(("FieldRecording", "read_field_recording"), "imukit.io.field"),
    "Recording": "imukit.io.recording",
    **dict.fromkeys(
        ("DEFAULT_CHUNK_ROWS", "FORMATS", "detect_format", "iter_chunks", "read"),
        "imukit.io.streaming",
    ),
}


__getattr__, __dir__ = lazy_members(globals(), _LAZY)


__all__ = [
    "DEFAULT_CHUNK_ROWS",
    "FORMATS",
    "CsvWriter",
    "FieldRecording",
    "Pairs",
    "Plan",
    "ReadError",
    "Recording",
    "detect_format",
    "iter_chunks",
    "read",
    "read_field_recording",
    "read_pairs",
    "read_plan",
    "write_csv",
    "write_pairs",
]
