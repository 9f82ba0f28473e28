"""Sans-I/O MAVLink microservices of the vehicle: decoded messages in, message objects out."""
