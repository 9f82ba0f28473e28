"""A parameter's value as MAVLink carries it: PARAM_VALUE / PARAM_SET's float32 field and the
MAV_PARAM_TYPE of each AP_Param type (AP_Int8, AP_Int16, AP_Int32, AP_Float), for both programs'
parameters (the autopilot's table and the SIM_ rows the simulator applies)."""
from __future__ import annotations

import struct

from pymavlink.dialects.v20 import ardupilotmega as mavlink

# by AP_Param type name (autopilot.params.ApType's names, uavlink.sim_params' `type`)
MAV_PARAM_TYPES = {"INT8": mavlink.MAV_PARAM_TYPE_INT8, "INT16": mavlink.MAV_PARAM_TYPE_INT16,
                   "INT32": mavlink.MAV_PARAM_TYPE_INT32, "FLOAT": mavlink.MAV_PARAM_TYPE_REAL32}


def float32(x: float) -> float:
    """x as the value field's float32 carries it."""
    return struct.unpack("<f", struct.pack("<f", x))[0]
