"""What both programs share about talking: connection URLs as pymavlink/MAVProxy write them, thin
asyncio endpoints (UDP in/out, TCP server), datagram framing, and the HIL contract's data types in
SI (hil_types). Bytes and SI values in, bytes and SI values out; the MAVLink units stay at each end."""
