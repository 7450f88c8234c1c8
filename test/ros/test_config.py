"""config/qrreader.yaml and the node's built-in defaults must not drift apart."""
from pathlib import Path

import yaml

from qrreader.ros.node import DEFAULTS

ROOT = Path(__file__).resolve().parents[2]


def test_yaml_holds_exactly_the_node_defaults():
    with open(ROOT / "config" / "qrreader.yaml") as f:
        assert yaml.safe_load(f) == DEFAULTS
