"""Path guidance after Beard & McLain, "Small Unmanned Aircraft", ch. 10-11.

paths    - Line, Orbit, GuidanceCommand value types
follower - vector-field path following (course, altitude and roll feed-forward commands)
manager  - waypoint path managers (radius switching, fillets, Dubins)
dubins   - Dubins path geometry
"""
