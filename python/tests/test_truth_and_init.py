"""The calls the sweeps stand on, against the command line: `evaluate(truth=)` is `evaluate
--truth --json`, `read_states` reads what `--initial-states` reads, `train(init=)` is `train
--init`."""

import json

import numpy as np
import pytest

import auv_dgm


@pytest.fixture(scope="module")
def norkyst(repo, tmp_path_factory):
    """A two-step NorKyst kinematic model, three lon/lat starts and a perturbed truth."""
    d = tmp_path_factory.mktemp("norkyst")
    forecast = repo / "data" / "norkyst800_subset_16Nov2015.nc"
    mission = (repo / "missions" / "norkyst_kinematic.toml").read_text().replace(
        "../data/norkyst800_subset_16Nov2015.nc", str(forecast)
    ).replace("[sampling]\n", "[sampling]\ninterior_points = 64\nterminal_points = 32\n")
    config = d / "mission.toml"
    config.write_text(mission + "[network]\nwidth = 6\nlayers = 1\n")
    model = auv_dgm.train(str(config), d / "run", steps=2, progress=False)
    states = d / "s.csv"
    states.write_text("lon,lat\n4.52,60.86\n4.9,60.55\n4.45,60.62\n")
    return {"dir": d, "config": config, "model": model, "states": states, "forecast": forecast}


def test_evaluate_in_a_truth_is_the_json_of_evaluate_truth(norkyst, run_cli):
    d = norkyst["dir"]
    truth = d / "truth.nc"
    run_cli("perturb", "--forecast", str(norkyst["forecast"]), "--out", str(truth),
            "--time-shift", "1", "--rms", "0.2", "--seed", "3")
    out = d / "e.json"
    run_cli("evaluate", "--model", str(d / "run" / "model.safetensors"),
            "--initial-states", str(norkyst["states"]), "--truth", str(truth), "--json", str(out))
    expected = json.loads(out.read_text())
    states = auv_dgm.read_states(norkyst["states"], norkyst["model"])
    got = auv_dgm.evaluate(norkyst["model"], states, truth=truth)
    assert got == expected
    assert got["truth"]["scored_in"]["file"] == str(truth)
    # Without a truth: the forecast's scores, which the truth changes.
    plain = auv_dgm.evaluate(norkyst["model"], states)
    assert "truth" not in plain and plain["original"] != got["original"]
    paper = auv_dgm.train(
        "[network]\nwidth = 4\nlayers = 1\n[sampling]\ninterior_points = 32\nterminal_points = 16\n",
        d / "paper", steps=2, progress=False,
    )
    with pytest.raises(ValueError, match="not trained in a forecast"):
        auv_dgm.evaluate(paper, auv_dgm.sample_states(2, seed=1), truth=truth)


def test_read_states_takes_lonlat_through_the_forecast_map(norkyst, run_cli):
    states = auv_dgm.read_states(norkyst["states"], norkyst["model"])
    assert states.shape == (3, 4) and not states[:, 2:].any()
    # lon 4.52, lat 60.86 in the forecast's polar stereographic plane (docs/geography.md).
    np.testing.assert_allclose(states[0, :2], [-2811389.7164, -1282409.4722], atol=1e-3)
    bad = norkyst["dir"] / "bad.csv"
    bad.write_text("x,y\n1.0\n")
    with pytest.raises(ValueError, match="bad.csv"):
        auv_dgm.read_states(bad)


def test_train_with_init_is_train_init(norkyst, run_cli, tmp_path):
    init = norkyst["dir"] / "run" / "model.safetensors"
    m = auv_dgm.train(str(norkyst["config"]), tmp_path / "py", steps=3, progress=False, init=init)
    run_cli("train", "--config", str(norkyst["config"]), "--init", str(init), "--steps", "3",
            "--out", str(tmp_path / "cli"))
    assert (tmp_path / "py" / "losses.csv").read_text() == (tmp_path / "cli" / "losses.csv").read_text()
    assert json.loads((tmp_path / "py" / "init.json").read_text()) == json.loads(
        (tmp_path / "cli" / "init.json").read_text()
    )
    # The fine-tuning schedule, as --init gives it.
    assert m.problem["training"]["learning_rate"] == pytest.approx(3e-4, rel=1e-12)
    with pytest.raises(ValueError, match="width"):
        auv_dgm.train("[network]\nwidth = 4\nlayers = 1\n", tmp_path / "other", steps=2,
                      progress=False, init=init)
