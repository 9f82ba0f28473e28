"""The simulator's state vector: 19 floats, each slot named here and nowhere else.

Its own module because the kernels that read the state (rigid_body, ground, dynamics) sit below
dynamics.py and cannot import it. The slot names are plain int constants, which numba freezes
into the compiled kernels as literals: naming a slot costs nothing per step. (numba caches each
kernel by its own file's timestamp, so after changing the layout clear sitl/__pycache__.)
"""
from __future__ import annotations

# Rigid body (rigid_body.py): position NED about home (m), velocity in body axes (m/s), attitude
# quaternion body->NED (scalar first), body rates (rad/s).
I_PN, I_PE, I_PD = 0, 1, 2
I_U, I_V, I_W = 3, 4, 5
I_Q0, I_Q1, I_Q2, I_Q3 = 6, 7, 8, 9
I_P, I_Q, I_R = 10, 11, 12
# Actuators and power: the two control surfaces' angles (rad) and rates (rad/s), surface 1 and 2 of
# the airframe's layout (servos.layout: for the elevon layout left and right), motor speed (rad/s),
# charge drawn (A h).
I_SURF1, I_SURF1_RATE = 13, 14
I_SURF2, I_SURF2_RATE = 15, 16
I_OMEGA = 17
I_CHARGE = 18
N_STATE = 19

# The vectors among the slots, for Python code that reads or sets one whole (not the kernels:
# they take the state as a tuple and read it slot by slot).
POS = slice(I_PN, I_PD + 1)
VEL_BODY = slice(I_U, I_W + 1)
QUAT = slice(I_Q0, I_Q3 + 1)
RATES = slice(I_P, I_R + 1)
