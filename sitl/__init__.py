"""The simulator: the paper's flying wing, its environment and its sensors.

The core modules (airframe, state, aerodynamics, propulsion, battery, servos, rigid_body, ground,
wind, sensors, simulator) are pure: time and inputs are arguments, no sockets, asyncio or clocks.
"""
