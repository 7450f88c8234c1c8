"""The parameter table (src/qrreader/ros/params.py) and the four places that show it must not drift apart:
the node's DEFAULTS, config/qrreader.yaml, the README's parameter table and the built dynamic_reconfigure
config (after a table change: `python -m qrreader.ros.params --write`, and catkin_make for the last)."""
from pathlib import Path

import yaml

from qrreader.ros import node, params

ROOT = Path(__file__).resolve().parents[2]


def test_yaml_holds_exactly_the_node_defaults():
    with open(ROOT / "config" / "qrreader.yaml") as f:
        assert yaml.safe_load(f) == node.DEFAULTS


def test_node_defaults_are_the_table():
    assert node.DEFAULTS == {p.name: p.default for p in params.TABLE if p.node}
    assert node.DETECTOR == ("effort", "decoder", "deadline_ms", "track", "backend", "device", "window", "C")


def test_yaml_file_is_the_generated_one():
    assert (ROOT / "config" / "qrreader.yaml").read_text() == params.render_yaml()


def test_readme_table_is_the_generated_one():
    readme = (ROOT / "README.md").read_text()
    assert params.render_readme_table() in readme
    # every parameter the node reads has its row (a row typed in by hand elsewhere would not be checked)
    section = readme.split("### Parameters", 1)[1].split("\n### ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| `~")]
    assert sorted(r.split("`")[1] for r in rows) == sorted("~" + p.name for p in params.TABLE)


def test_dynamic_reconfigure_config_is_built_from_the_table():
    from qrreader.cfg import QRReaderConfig as built

    rc = {p.name: p for p in params.TABLE if p.rc}
    assert set(built.defaults) == set(rc)
    for name, p in rc.items():
        assert built.defaults[name] == p.default, name
        assert built.level[name] == p.rc, name
        if p.lo is not None:
            assert (built.min[name], built.max[name]) == (p.lo, p.hi), name


def test_reader_keywords_and_choices():
    kw = params.reader_kwargs(dict(node.DEFAULTS, window=41, device=""))
    assert kw == {"effort": "balanced", "decoder": "grid", "deadline_ms": 250.0, "track": True, "backend": "auto",
                  "device": None, "window": 41, "C": 10}
    assert "deadline_ms" not in params.reader_kwargs(dict(node.DEFAULTS, deadline_ms=0.0))   # 0: none
    params.check_choices(node.DEFAULTS)
    import pytest
    with pytest.raises(ValueError, match="~image_transport must be 'raw' or 'compressed', got 'theora'"):
        params.check_choices(dict(node.DEFAULTS, image_transport="theora"))
