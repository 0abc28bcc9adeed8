"""A network conditioned on the target from Python: `target=` on load, train, control and
sample_states, refused where the command line refuses `--target`."""
import numpy as np
import pytest

import auv_dgm

WATER = (-2840000.0, -1300000.0)
OTHER = (-2870000.0, -1270000.0)


def test_a_conditioned_model_steers_for_the_target_asked_for(repo, tmp_path):
    mission = (repo / "missions" / "norkyst_region.toml").read_text().replace(
        "../data/norkyst800_subset_16Nov2015.nc",
        str(repo / "data" / "norkyst800_subset_16Nov2015.nc"),
    ).replace("[sampling]\n", "[sampling]\ninterior_points = 64\nterminal_points = 32\n")
    config = tmp_path / "mission.toml"
    config.write_text(mission.replace("[training]", "[network]\nwidth = 6\nlayers = 1\n[training]"))
    with pytest.raises(ValueError, match="target"):
        auv_dgm.sample_states(3, config=config, distance=(10000.0, 30000.0))
    states = auv_dgm.sample_states(3, config=config, distance=(10000.0, 30000.0), target=WATER)
    d = np.hypot(states[:, 0] - WATER[0], states[:, 1] - WATER[1])
    assert np.all((d >= 10000.0) & (d <= 30000.0)), d
    # A bad target is refused before training.
    with pytest.raises(ValueError, match="land"):
        auv_dgm.train(str(config), tmp_path / "bad", steps=2, progress=False,
                      target=(-2860000.0, -1330000.0))
    assert not (tmp_path / "bad" / "model.safetensors").exists()
    model = auv_dgm.train(str(config), tmp_path / "run", steps=2, progress=False, target=WATER)
    assert tuple(model.protocol["target"]) == WATER
    path = tmp_path / "run" / "model.safetensors"
    with pytest.raises(ValueError, match="target"):
        auv_dgm.load(path)
    with pytest.raises(ValueError, match="outside problem.target_region"):
        auv_dgm.load(path, target=(-2700000.0, -1300000.0))
    # Terminal guidance (3 target radii): 1 km east of a target the heading is due west, for
    # the target the model was loaded for and for another one asked at the call.
    east = lambda t: np.array([[t[0] + 1000.0, t[1]]])
    np.testing.assert_allclose(model.control(100.0, east(WATER)), [np.pi], atol=1e-12)
    np.testing.assert_allclose(
        model.control(100.0, east(OTHER), target=OTHER), [np.pi], atol=1e-12
    )
    other = auv_dgm.load(path, target=OTHER)
    np.testing.assert_array_equal(
        other.control(100.0, states), model.control(100.0, states, target=OTHER)
    )
    with pytest.raises(ValueError, match="land"):
        model.control(100.0, states, target=(-2860000.0, -1330000.0))
    # The target as `--target`'s text, in metres or in longitude/latitude (NorKyst-800's
    # spherical north-polar stereographic map, inverted by hand here): the same controls.
    R, k0 = 6371000.0, 0.9330127018922193
    lon = float(70.0 + np.degrees(np.arctan2(OTHER[0], -OTHER[1])))
    lat = float(90.0 - np.degrees(2.0 * np.arctan(np.hypot(*OTHER) / (2.0 * R * k0))))
    for text in (f"{OTHER[0]},{OTHER[1]}", f"lon={lon!r},lat={lat!r}"):
        np.testing.assert_allclose(
            model.control(100.0, states, target=text), other.control(100.0, states), atol=1e-9
        )
    geo = auv_dgm.load(path, target=f"lon={lon!r},lat={lat!r}")
    np.testing.assert_allclose(geo.protocol["target"], OTHER, atol=1e-6)
    with pytest.raises(ValueError, match="give both lon= and lat="):
        model.control(100.0, states, target="lon=4.6")
