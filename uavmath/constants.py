"""Physical constants both programs use, defined once."""

STANDARD_GRAVITY = 9.80665  # m/s^2, the standard acceleration of gravity (CGPM 1901)
