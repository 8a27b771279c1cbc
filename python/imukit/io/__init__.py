"""Reading and writing recordings: ``imukit.io.read(path, format=None)`` -> :class:`Recording`.

Formats (:data:`FORMATS`): delimited text with detected columns, delimiter and
units (``csv``), EuRoC/TUM-VI ``imu0/data.csv`` (``euroc``), the two-file ASCII
layout of the hand-held method (``imu_tk``), Ferraris-protocol sessions as imucal
stores them (``imucal``), ROS 1/2 bags (``rosbag``, optional extra ``ros``) and
PX4 ULog (``ulog``, optional extra ``px4``). :func:`iter_chunks` streams any of them
in bounded memory; :class:`CsvWriter` / :func:`write_csv` write CSV with units in
the header.
"""

from __future__ import annotations

from imukit.io.csv import CsvWriter, write_csv
from imukit.io.errors import ReadError
from imukit.io.recording import Recording
from imukit.io.streaming import DEFAULT_CHUNK_ROWS, FORMATS, detect_format, iter_chunks, read

__all__ = [
    "DEFAULT_CHUNK_ROWS",
    "FORMATS",
    "CsvWriter",
    "ReadError",
    "Recording",
    "detect_format",
    "iter_chunks",
    "read",
    "write_csv",
]
