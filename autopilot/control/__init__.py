"""Feedback control loops (pure cores: time step passed in, no I/O)."""
