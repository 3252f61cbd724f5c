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


def test_modes_choose_the_flights_of_an_evaluation_and_reach_the_search(monkeypatch):
    # GIVEN --modes attitude,attitude-impaired (an autopilot without actuator setpoints, PX4 >= v1.14)
    # THEN every evaluation flies exactly those, and the file's header says how to regenerate it
    import argparse

    import harness.tune as tune
    seen = []

    def fake_cost(scenario, name, g, modes=(), duration=None, draws=(), seed=None):
        seen.append(modes)
        return {"cost": 1.0 + len(seen), "modes": {}}     # every proposal worse: rejected
    monkeypatch.setattr(tune, "cost_of", fake_cost)
    tune.tune_controller("px4_sih", "hgdo-nn-afsmc", 3, 1, log=lambda s: None, modes=("attitude", "attitude-impaired"))
    assert seen and all(m == ("attitude", "attitude-impaired") for m in seen)
    a = argparse.Namespace(scenario="px4_sih", budget=3, seed=1, duration=15.0, draws=0)
    head = tune._header(a, ("attitude", "attitude-impaired"), 1.0)
    assert "--duration 15 --modes attitude,attitude-impaired" in head[1]
    assert "actuator mode" not in head[3] and "degraded link" in head[3]


def test_unknown_mode_is_one_line_and_exit_2(capsys):
    from harness.tune import main
    assert main(["--modes", "attitude,hover", "--controllers", "rfbl"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == ["harness.tune: --modes takes actuator, attitude, attitude-impaired"]
