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


def test_draws_add_actuator_flights_on_spread_plants_not_the_campaigns():
    from harness.sweep import draw
    from harness.tune import CONDITIONS, DRAW_MODE, TUNE_DRAW_SEED, flights, tuning_draws
    ds = tuning_draws(2)
    assert ds == [draw(TUNE_DRAW_SEED, 0), draw(TUNE_DRAW_SEED, 1)]
    assert all(d != draw(1, i) for d in ds for i in range(200))      # never a campaign (seed 1) plant
    plan = flights("delivery", tuple(CONDITIONS), ds, seed=None)
    assert [p[0] for p in plan] == [*CONDITIONS, "draw0-actuator", "draw1-actuator"]
    for (_, sc, mode, seed, impair), d in zip(plan[3:], ds):
        assert mode == DRAW_MODE and impair is None and seed == d["noise_seed"]
        assert sc.sitl["uncertainty"]["mass"] == d["mass"] and sc.sitl["disturbance"]["phase_s"] == d["disturbance_phase_s"]
    assert [p[2] for p in plan[:3]] == [CONDITIONS[k][0] for k in CONDITIONS]
