"""Gamepad teleoperation: Linux evdev events (no evdev package needed) mapped to commands."""
