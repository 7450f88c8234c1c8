"""Issue 6: a short soak in the suite (bench/soak.py runs the long one): 500 640x480 bgr8 frames at 20 Hz
through a real node process, half of them with codes. No wrong or false code, the node alive, its memory
flat after the warm-up, and no backlog (the latency of the last frames no worse than that of the first).
About 35 s.
"""

import pytest

from conftest import NodeProcess

from bench import soak


@pytest.fixture(scope="module")
def soak_node(ros_node, tmp_path_factory):
    n = NodeProcess("/soak", tmp_path_factory.mktemp("soak") / "node.log", compressed=False,
                    params={"stats_period": 0})
    yield n
    n.stop()


def test_short_soak(soak_node):
    pid = soak.node_pid("/qrreader_soak", caller="/test_qrreader")
    s = soak.Soak("/soak/image", "/soak/qr_codes", pid, frames=500, rate=20,
                  alive=lambda: soak_node.proc.poll() is None)
    try:
        rep = s.run()
    finally:
        s.close()
    summary = {k: rep[k] for k in ("frames_answered", "dropped", "rate_processed_hz", "latency_ms", "rss_kb",
                                   "rss_growth_pct", "wrong_codes", "false_codes", "missed_codes")}
    assert soak_node.proc.poll() is None, "the node died"
    assert rep["wrong_codes"] == 0 and rep["false_codes"] == 0, summary
    # Not a rate (a shared 2-core VM drops frames, CI3 answered 248 of 500): the node answers all along, some frame
    # in every tenth of the stream (the latency tenths below compare the first and the last)
    assert {10 * i // s.frames for i in s.results} == set(range(10)), summary
    assert rep["missed_codes"] <= rep["frames_answered"] // 50, summary
    assert rep["rss_growth_pct"] < 5, summary
    lat = rep["latency_ms"]
    assert lat["last_tenth_mean"] < max(3 * lat["first_tenth_mean"], 300), summary   # no backlog
