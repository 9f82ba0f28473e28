"""Transport glue both programs share: connection URLs as pymavlink/MAVProxy write them, and thin
asyncio endpoints (UDP in/out, TCP server). Bytes in, bytes out; no MAVLink knowledge here."""
