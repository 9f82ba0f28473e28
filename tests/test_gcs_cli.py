"""`uav-gcs` dispatches from one table of subcommands: the help lists them in order, and a bad
argument or file is one error line with exit code 2, whichever subcommand meets it."""
import pytest

from gcs_tools.__main__ import SUBCOMMANDS, main

ORDER = ["step-response", "tune", "compare-paths", "bench", "fly", "montecarlo", "mission", "param", "arm",
         "disarm", "mode", "rtl", "takeoff", "goto", "record", "plot", "watch", "logs", "regress", "soak", "params-doc", "up"]


def test_the_help_lists_every_subcommand_in_order(capsys):
    assert list(SUBCOMMANDS) == ORDER
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "{" + ",".join(ORDER) + "}" in out.replace("\n", "").replace(" ", "")
    for name, cmd in SUBCOMMANDS.items():
        assert " ".join(cmd.help.replace("%%", "%").split()[:4]) in " ".join(out.split()), name


@pytest.mark.parametrize("argv, error", [
    (["mission", "upload"], "uav-gcs mission: error: mission upload needs a FILE"),
    (["mission", "check"], "uav-gcs mission check: error: mission check needs a FILE (.waypoints or .plan)"),
    (["montecarlo", "--runs", "0"], "uav-gcs montecarlo: error: --runs 0: at least 1 run"),
    (["montecarlo", "--noise-scale", "2,1"],
     "uav-gcs montecarlo: error: --noise-scale '2,1': expected finite 0 <= LO <= HI"),
    (["fly", "missions/nope.waypoints", "--check"],
     "uav-gcs fly: error: missions/nope.waypoints: no expectations file missions/nope.expect.toml"),
    (["fly", "missions/square.waypoints", "--param", "WP_RADIUS"],
     "uav-gcs fly: error: --param 'WP_RADIUS': expected NAME=VALUE with a number"),
    (["logs", "download", "3"], "uav-gcs logs: error: download needs a log id and a file: uav-gcs logs download ID FILE"),
    (["--signing-key", "/nonexistent", "arm"], "uav-gcs: error: /nonexistent: no such signing key file"),
])
def test_errors_are_one_line_and_exit_code_2(argv, error, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == error + "\n"


def test_a_usage_error_is_argparse_s_exit_code_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["takeoff", "abc"])
    assert e.value.code == 2
    assert "uav-gcs takeoff: error: argument alt: invalid float value: 'abc'" in capsys.readouterr().err


def test_an_expectations_file_s_params_must_be_numbers(tmp_path):
    from gcs_tools.fly import load_expectations
    f = tmp_path / "m.expect.toml"
    f.write_text('[params]\nBATT_LOW_MAH = 1500\nWP_RADIUS = "far"\n')
    with pytest.raises(ValueError, match=r"m.expect.toml: \[params\] WP_RADIUS = 'far' is not a number"):
        load_expectations(f)
    f.write_text('[params]\nBATT_LOW_MAH = 1500\n')
    assert load_expectations(f)["params"] == {"BATT_LOW_MAH": 1500}


@pytest.mark.parametrize("argv", [["fly", "missions/square.waypoints", "--plot", "out.png"],
                                  ["plot", "flight.tlog", "--out", "out.png"]])
def test_a_plot_without_matplotlib_is_refused_before_anything_is_flown(argv, monkeypatch, capsys):
    # The Docker image leaves matplotlib out: a plot asked for there says so at once, in one line
    # (the mission is not flown first, the log not read).
    import sys
    monkeypatch.setitem(sys.modules, "matplotlib", None)   # `import matplotlib` raises ImportError
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"uav-gcs {argv[0]}: error: plots need matplotlib") and err.count("\n") == 1
