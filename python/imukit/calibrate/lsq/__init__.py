"""The parts of :func:`imukit.calibrate.least_squares`, one concept each.

- :mod:`~imukit.calibrate.lsq.design`: the arguments as rows to fit (raw rows, or
  the sufficient statistics of conditions);
- :mod:`~imukit.calibrate.lsq.solve`: the weighted QR solve, the unit covariance
  ``(Z W Z^T)^-1``, the Huber reweighting;
- :mod:`~imukit.calibrate.lsq.sigma`: the noise sigma (given, from the samples or
  from the conditions), the lack-of-fit test, the parameter covariance;
- :mod:`~imukit.calibrate.lsq.terms`: the sensor-level terms (asymmetry, k2, k3,
  dead zone) fitted jointly with M and b.
"""
