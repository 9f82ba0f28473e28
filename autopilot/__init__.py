"""Autopilot: pure control and guidance cores plus the MAVLink service around them."""
