"""Emulated buses for tests and benchmarks: the device side of each real-bus protocol."""
