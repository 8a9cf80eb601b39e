"""Errors of the calibration procedures."""

from __future__ import annotations


class CalibrationRefusedError(ValueError):
    """A procedure's result is implausible; the message says why and what to do. Nothing is written."""
