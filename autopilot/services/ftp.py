"""MAVLink FTP (https://mavlink.io/en/services/ftp.html), answered with a NAK: this autopilot
serves no files. Ground stations that try FTP before the parameter protocol (MAVProxy asks for
@PARAM/param.pck) then fall back at once instead of after their timeout. FTP is not advertised
in AUTOPILOT_VERSION, so QGroundControl does not ask. The payload header is pymavlink's FTP_OP.
"""
from __future__ import annotations

import struct

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.mavftp_op import OP_Ack, OP_Nack, OP_OpenFileRO, OP_ResetSessions, OP_TerminateSession, FTP_OP

_HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, pad, offset
ERR_FILE_NOT_FOUND = 10
ERR_UNKNOWN_COMMAND = 7
# Closing sessions always succeeds: there are none.
_ACKED = (OP_TerminateSession, OP_ResetSessions)


def reply(msg, target: tuple[int, int]):
    """The FILE_TRANSFER_PROTOCOL answer to a request, or None for what is not a request."""
    payload = bytes(msg.payload)
    if len(payload) < _HEADER.size:
        return None
    seq, session, opcode, _, _, _, _, _ = _HEADER.unpack_from(payload)
    if opcode in (OP_Ack, OP_Nack):  # a reply, not a request: nothing to answer
        return None
    # The spec: the reply's sequence number is the request's plus one.
    if opcode in _ACKED:
        op = FTP_OP((seq + 1) & 0xFFFF, session, OP_Ack, 0, opcode, 0, 0, None)
    else:
        error = ERR_FILE_NOT_FOUND if opcode == OP_OpenFileRO else ERR_UNKNOWN_COMMAND
        op = FTP_OP((seq + 1) & 0xFFFF, session, OP_Nack, 1, opcode, 0, 0, bytearray([error]))
    body = op.pack()
    return mavlink.MAVLink_file_transfer_protocol_message(0, *target, list(body.ljust(251, b"\0")))
