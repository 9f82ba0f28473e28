"""Pure math shared by the simulator and the autopilot: rotations, geodesy, standard atmosphere.

`sitl` and `autopilot` never import each other; whatever both need lives here, once.
Everything is plain floats and the `math` module: these functions run inside the physics step.
"""
