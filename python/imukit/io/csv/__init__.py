"""Delimited text recordings (CSV, TSV, whitespace): layout detection, chunked reading, writing.

One module each: :mod:`~imukit.io.csv.sniff` (the layout), :mod:`~imukit.io.csv.read`
(chunks of a :class:`~imukit.io.recording.Recording`), :mod:`~imukit.io.csv.write`
(:class:`CsvWriter`), :mod:`~imukit.io.csv.pairs` (known-input pairs tables).

Detection, from the first lines of the file:

- **delimiter**: ``,``, ``;``, tab or ``|`` when every sampled line splits into the
  same number of fields, else whitespace;
- **header**: the first non-comment line when it holds names; else the last
  ``#`` comment line above the data when it splits like the data (EuRoC's
  ``#timestamp [ns],w_RS_S_x [rad s^-1],...``); ``# key: value`` comment lines
  above the header are kept as metadata;
- **columns** by name (case, ``_``, ``.`` and spaces ignored): time (``t``, ``time``,
  ``timestamp``, ``stamp``), sample number (``n_samples``, ``sample``, ``index``),
  accelerometer (``ax``, ``acc_x``, ``accel_x``, ``a_RS_S_x``,
  ``linear_acceleration.x``; ``a1..aN`` for redundant clusters), gyroscope
  (``gx``, ``gyr_x``, ``gyro_x``, ``w_RS_S_x``, ``angular_velocity.x``;
  ``g1..gN``), temperature (``temp``, ``temperature``), pairs tables
  (``in_x, in_y, in_z, out_1..out_N``, optional ``condition``); any other column
  is carried along in :attr:`Recording.extra`: float64 when its first value is a
  number, else text (str), so that a label column is kept, never refused;
- **units**: from the name (``ax [g]``, ``gx (deg/s)``, ``t_ns``, ``acc_x_mps2``),
  else from ``# accel_unit: g``-style metadata, else guessed from the first chunk
  (:mod:`imukit.units`) with a warning that says how to override.

Rows are parsed by the core (:func:`imukit._core.parse_text`) in blocks of bytes; a
row with fewer or more fields than the header, a field that is not a number, and
time that runs backwards (within a chunk or across chunks) are refused with the
line or sample.

Every detection can be overridden: ``delimiter``, ``columns`` (one role per file
column, e.g. ``"t,ax,ay,az,gx,gy,gz"``, ``_`` to skip), ``accel_unit``,
``gyro_unit``, ``time_unit``, ``temperature_unit``, ``rate`` (Hz, for files that
have only sample numbers).
"""

from __future__ import annotations

from imukit.io.csv.pairs import Pairs, Plan, read_pairs, read_plan, write_pairs
from imukit.io.csv.read import DEFAULT_CHUNK_ROWS, Progress, iter_csv
from imukit.io.csv.sniff import SNIFF_LINES, CsvLayout, sniff
from imukit.io.csv.write import CsvWriter, write_csv

__all__ = [
    "DEFAULT_CHUNK_ROWS",
    "SNIFF_LINES",
    "CsvLayout",
    "CsvWriter",
    "Pairs",
    "Plan",
    "Progress",
    "iter_csv",
    "read_pairs",
    "read_plan",
    "sniff",
    "write_csv",
    "write_pairs",
]
