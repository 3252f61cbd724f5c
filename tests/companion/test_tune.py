"""harness.tune: the written gains file loads strictly and records the procedure."""

from harness.tune import START, TUNED, write_gains
from companion.config import load_gains


def test_written_gains_file_round_trips(tmp_path):
    rec = {"cost": 0.05, "modes": {"actuator": {"rmse": 0.04}, "attitude": {"rmse": 0.06}}}
    out = tmp_path / "delivery.toml"
    write_gains(out, {n: (dict(START[n]), rec) for n in TUNED}, ["command: python -m harness.tune", "seed 1"])
    text = out.read_text()
    assert text.startswith("# command: python -m harness.tune")
    g = load_gains(out)
    for n in ("hgdo-nn-afsmc", "rfbl", "nftsmc"):
        tab = g.for_controller(n)
        for k in TUNED[n]:
            assert getattr(tab, k) == START[n][k]


def test_every_controller_has_the_same_budget_of_tuned_gains():
    assert len({len(v) for v in TUNED.values()}) == 1     # same search dimension for all three
