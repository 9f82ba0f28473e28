"""The default path manager removes the paper's named shortcoming: no readjusting at each corner."""
from analysis.compare import compare_path_managers


def test_fillets_cut_corner_overshoot_and_cross_track_error():
    r = compare_path_managers()
    old, new = r["paper_radius_switch"], r["fillet_half_plane"]
    assert new["corner_overshoot_m"] < 0.5 * old["corner_overshoot_m"]
    # (against the square's sides: the 70 m fillets cut each corner by R (sqrt 2 - 1) = 29 m by design)
    assert new["xtrack_rms_m"] < 0.7 * old["xtrack_rms_m"]
    assert new["lap_time_s"] < old["lap_time_s"]  # no detour to readjust at each waypoint
