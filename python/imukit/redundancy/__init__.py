"""Redundant clusters: fault detection, isolation and reconfiguration from the
parity space of N > 3 sensors of one kind.

:class:`ParityMonitor` watches a cluster's outputs (chi-square test for abrupt
faults, CUSUM bank for drifts, isolation by the generalized likelihood over the
sensors' parity directions), says what a geometry can detect and isolate
(:meth:`ParityMonitor.minimum_detectable_bias`, :attr:`ParityMonitor.isolability`)
and rebuilds the cluster without a failed sensor (:meth:`ParityMonitor.without`).
"""

from __future__ import annotations

from imukit.redundancy.design import Isolability, parity_matrix
from imukit.redundancy.monitor import MonitorResult, ParityMonitor, Reconfiguration

__all__ = ["Isolability", "MonitorResult", "ParityMonitor", "Reconfiguration", "parity_matrix"]
