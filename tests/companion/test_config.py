"""[companion] tables and gains files: strict loading."""

import dataclasses

import pytest

from companion.config import CompanionConfig, load_companion_config, load_gains
from companion.control.registry import controller_from_scenario
from mavlink_defs.config import ConfigError
from mavlink_defs.scenario import load_scenario


@pytest.mark.parametrize("name", ["paper", "delivery"])
def test_bundled_scenarios_and_gains_load(name):
    scn = load_scenario(name)
    cc = load_companion_config(scn)
    assert isinstance(cc, CompanionConfig) and cc.gains == name
    g = load_gains(cc.gains)
    for n in ("hgdo-nn-afsmc", "hgdo-nn-afsmc-literal", "hgdo-nn-afsmc-spread", "rfbl", "nftsmc"):
        g.for_controller(n)
    c = controller_from_scenario(scn)
    assert c.rate_hz == cc.actuator_rate_hz


def test_paper_gains_are_the_papers():
    # the paper's printed gains; gains/paper.toml is the tuner's output (harness/tune.py)
    g = load_gains("paper_as_printed").for_controller("hgdo-nn-afsmc")
    assert (g.eps1, g.eps2, g.k1, g.k2, g.g1, g.g2, g.mu1, g.mu2, g.n_neurons, g.centre, g.width) == \
        (0.01, 0.01, 250.0, 270.0, 0.2, 0.2, 0.7, 0.7, 40, 0.0, 4.0)


def test_unknown_companion_key_rejected():
    scn = load_scenario("paper")
    bad = dataclasses.replace(scn, companion={**scn.companion, "colour": "red"})
    with pytest.raises(ConfigError) as ei:
        load_companion_config(bad)
    assert "colour" in str(ei.value)


def test_bad_gains_file_rejected(tmp_path):
    p = tmp_path / "g.toml"
    p.write_text("[rfbl]\nkp_pos = 1.0\n")
    with pytest.raises(ConfigError):           # missing required keys
        load_gains(p)
    p.write_text("[pid]\nkp = 1.0\n")
    with pytest.raises(ConfigError):           # unknown table
        load_gains(p)
