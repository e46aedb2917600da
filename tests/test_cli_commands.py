"""The command line's shape: nested actions with only their own options,
help that renders, and old spellings refused with the new one."""

import pytest

from fibrousx.cli import build_parser, main


def code_and_error(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err.strip()


@pytest.mark.parametrize("command", [[], ["curve"], ["fit"], ["run"], ["sample"], ["invert"], ["migrate"],
                                     ["sweep"], ["network"], ["network", "generate"], ["network", "load"],
                                     ["network", "fit"], ["report"], ["reproduce"]])
def test_every_help_renders(command, capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args([*command, "--help"])
    assert exc.value.code == 0
    assert "usage: fibrousx" in capsys.readouterr().out


def test_network_actions_take_only_their_own_options(capsys):
    """A load option given to generate is refused naming the action (the flat
    parser took it and ignored it)."""
    code, err = code_and_error(["network", "generate", "--test", "shear", "--out", "net"], capsys)
    assert code == 2 and err == ("fibrousx: error: network generate takes no --test shear "
                                 "(see fibrousx network generate --help)")
    code, err = code_and_error(["network", "fit", "net.json", "--window", "100"], capsys)
    assert code == 2 and "network fit takes no --window 100" in err


def test_network_options_before_the_action_are_refused_with_the_new_order(capsys):
    code, err = code_and_error(["network", "--window", "300", "generate", "--seed", "1"], capsys)
    assert code == 2
    assert err.startswith("fibrousx: error: network: the options come after the action now: "
                          "fibrousx network generate --window 300 --seed 1")


def test_network_help_states_units_and_defaults(capsys):
    from fibrousx.network import defaults

    with pytest.raises(SystemExit):
        build_parser().parse_args(["network", "generate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"window size, µm (default {defaults.WINDOW:g})" in text
    assert f"collagen concentration, mg/ml (default {defaults.CONCENTRATION:g})" in text


def test_layer_thickness_policy():
    """Given, else from the concentration (App. A: t = ρ_L^(-1/2)), else the file's, else refused."""
    from fibrousx.network import defaults
    from fibrousx.network.sizing import Concentration, NetworkError

    assert defaults.layer_thickness({"thickness": 9.0}, "n.json", thickness=2.0, rho_c=3.0) == 2.0
    assert defaults.layer_thickness({"thickness": 9.0}, "n.json", rho_c=4.0) == Concentration(rho_c=4.0).thickness
    assert defaults.layer_thickness({"thickness": 9.0}, "n.json") == 9.0
    with pytest.raises(NetworkError, match="n.json has no concentration: give --thickness"):
        defaults.layer_thickness({}, "n.json")
