import pytest

from binpick.errors import ScenarioError
from binpick.loader import dump_scenario, load_scenario
from binpick.spec import Scenario


def test_defaults_load_and_round_trip(tmp_path):
    s = load_scenario({})
    assert isinstance(s, Scenario)
    path = tmp_path / "s.yaml"
    dump_scenario(s, path)
    assert load_scenario(path) == s


def test_named_scenarios_load():
    for name in ("clutter_3d", "clutter_planar", "ycb_pile"):
        assert load_scenario(name).name == name


@pytest.mark.parametrize("data, match", [
    ({"sede": 1}, "unknown key.*sede"),
    ({"scene": {"objects": {"cout": 3}}}, r"scene\.objects\.cout"),
    ({"scene": {"objects": {"count": 0}}}, r"scene\.objects\.count=0"),
    ({"scene": {"objects": {"count": -4}}}, r"count=-4"),
    ({"scene": {"objects": {"count": "many"}}}, "expected an integer"),
    ({"physics": {"contact_model": "soft"}}, "expected one of"),
    ({"scene": {"bin": {"inner_size": [0.3, -0.2, 0.1]}}}, r"inner_size\[1\]"),
    ({"scene": {"primitives": {"min_size": -0.01}}}, "min_size"),
    ({"physics": {"time_step": 0}}, "time_step"),
])
def test_bad_scenarios_name_the_field(data, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario(data)


def test_malformed_yaml_is_a_scenario_error(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("scene: [unclosed\n")
    with pytest.raises(ScenarioError, match="malformed YAML"):
        load_scenario(path)


def test_unknown_scenario_name_lists_choices():
    with pytest.raises(ScenarioError, match="clutter_3d"):
        load_scenario("no_such_scenario")


def test_rpy_tag_converts_degrees():
    import math

    import yaml

    from binpick.loader import _Loader

    assert yaml.load("!Rpy {deg: [0, 90, 180]}", Loader=_Loader) == pytest.approx(
        [0, math.pi / 2, math.pi])


def test_long_inline_yaml_text_loads():
    text = "seed: 5\n" + "".join(f"# comment line {i}\n" for i in range(400))
    assert load_scenario(text).seed == 5
