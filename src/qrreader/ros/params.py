"""The node's parameter table: the one place a private parameter of qrreader_node is declared.

From TABLE come the node's DEFAULTS (node.py), config/qrreader.yaml, the README's parameter table and the
dynamic_reconfigure parameters (cfg/QRReader.cfg loads this file with runpy: stdlib only here, no
rospy, no package imports at the top; make_reader imports qrreader when called). Adding a parameter is one P(...) line below, then

    python -m qrreader.ros.params --write      # rewrites config/qrreader.yaml and the README table

test/ros/test_config.py fails while the YAML, the README or the built dynamic_reconfigure config differ
from the table.
"""
import json
import sys
import textwrap


class P:
    """One private parameter. text: its meaning (README and YAML comment). rc: dynamic_reconfigure level
    (1: the Reader is rebuilt, 2: applied to the next frame; None: start-up only) with lo, hi bounds for
    numbers. choices: allowed string values, (value, meaning) pairs. reader: passed to qrreader.Reader as
    the keyword of the same name, with `unset` (the default's "automatic") given as None."""

    def __init__(self, name, default, group, unit, text, rc=None, lo=None, hi=None, choices=(), reader=False,
                 unset=None, node=True, omit_unset=False):
        self.name, self.default, self.group, self.unit, self.text = name, default, group, unit, text
        self.rc, self.lo, self.hi, self.choices = rc, lo, hi, tuple(choices)
        self.reader, self.unset, self.node, self.omit_unset = reader, unset, node, omit_unset


GROUPS = {"input": "Image input", "detector": "Detector (qrreader.Reader)", "logging": "Logging and diagnostics",
          "lazy": "Lazy processing", "pose": "Pose from camera_info", "tf": "TF frames",
          "zbar": "zbar_ros compatibility (std_msgs/String on `barcode`)", "rviz": "rviz"}

TABLE = [
    P("image_transport", "raw", "input", "-", "image_transport as every image_transport node takes it "
      "(`_image_transport:=compressed`): `raw` subscribes `image` (sensor_msgs/Image), `compressed` "
      "subscribes `<image>/compressed` (sensor_msgs/CompressedImage, jpeg/png)",
      choices=(("raw", "sensor_msgs/Image"), ("compressed", "sensor_msgs/CompressedImage"))),
    P("compressed", False, "input", "-", "`true` is the same as `image_transport: compressed` (older name)"),
    P("max_rate", 0.0, "input", "Hz", "read at most this many frames per second; the others are skipped "
      "in the callback and counted (`frames skipped (max_rate)`); 0 = every frame", rc=2, lo=0.0, hi=1000.0),
    P("workers", 1, "detector", "-", "frames read at once, each by a Reader of its own on a thread of its own: "
      "2 keeps up with a camera whose frames take longer than its period now and then, at up to twice the CPU; "
      "results may then be published out of stamp order; start-up only", lo=1, hi=8),
    P("effort", "balanced", "detector", "-", "how much work a frame gets (qrreader.options.EFFORTS): `fast` "
      "(the first pass and a window fitted to finder-like left-overs, a small ZBar budget), `balanced` (no lost-finder search, half the ZBar calls and pixels), "
      "`thorough` (every pass)",
      rc=1, reader=True, choices=(("fast", "the first pass and a fitted window"), ("balanced", "no lost-finder search"),
                                  ("thorough", "every pass"))),
    P("decoder", "grid", "detector", "-", "`grid`: each located code's sampled module grid read by the grid "
      "decoder (Reed-Solomon decides), ZBar only on crops whose grids do not read; `zbar`: every rendering to ZBar "
      "(the thesis's route)", rc=1, reader=True,
      choices=(("grid", "the grid decoder, ZBar on crops its grids miss"), ("zbar", "ZBar on every rendering"))),
    P("deadline_ms", 250.0, "detector", "ms", "per frame: no new pass, triplet or ZBar call starts after this "
      "long, and the frame is published with what it read (counted as cut short); 0 = none",
      rc=1, lo=0.0, hi=10000.0, reader=True, unset=0.0, omit_unset=True),
    P("track", True, "detector", "-", "read the previous frame's codes first at their corners (one ZBar call "
      "each while a code stays within its quiet zone; its corners then come from this frame's finder "
      "patterns); the whole frame is still scanned for new codes (qrreader.tracking)", rc=1, reader=True),
    P("backend", "auto", "detector", "-", "`auto` (OpenCL on a GPU, else the compiled CPU backend), `cpu`, "
      "`opencl`, `numpy`", rc=1, reader=True,
      choices=(("auto", "OpenCL on a GPU (or the device named), else the compiled CPU backend"),
               ("cpu", "compiled (Numba), on the thread that reads the frame"), ("opencl", "OpenCL only (refused when unavailable)"),
               ("numpy", "the NumPy reference (slower)"))),
    P("device", "", "detector", "-", "OpenCL device: `gpu`, `cpu`, `P:D` indices or part of the device "
      "name (`auto` then uses it); empty: `$QRREADER_OPENCL_DEVICE`, else the first GPU",
      rc=1, reader=True, unset=""),
    P("window", 0, "detector", "pixels, odd", "adaptive-threshold window side (an even value is raised by "
      "one); 0 = chosen from the image size", rc=1, lo=0, hi=255, reader=True, unset=0),
    P("C", 10, "detector", "grey levels (0-255)", "adaptive-threshold offset: a pixel is dark when it is "
      "more than C below its window mean", rc=1, lo=0, hi=255, reader=True),
    P("stats_period", 10.0, "logging", "s", "period of the received/processed/dropped/skipped log line; "
      "0 = never"),
    P("frame_timeout", 5.0, "logging", "s", "diagnostics WARN when no frame arrived for this long while "
      "the image is subscribed and somebody listens to an output; 0 = never", rc=2, lo=0.0, hi=3600.0),
    P("master_check_period", 2.0, "logging", "s", "how often the node asks the master whether it was "
      "restarted (then it registers its topics, services and parameters again); 0 = never"),
    P("lazy", True, "lazy", "-", "read frames only while somebody subscribes to an output: `qr_codes`, "
      "`barcode`, `~debug_image`, `~markers`, or `/tf` when poses are on (camera_info used and a code size "
      "set); the first subscriber resumes it"),
    P("lazy_unsubscribe", False, "lazy", "-", "with `~lazy`: also unsubscribe from the image while nobody "
      "listens (saves the transfer; `barcode_reader_node`: `true`)"),
    P("use_camera_info", True, "pose", "-", "subscribe `camera_info` for poses; without one there is simply "
      "no pose (no warning)"),
    P("rectified", False, "pose", "-", "`false`: raw images (`image_raw`), camera model K and D; `true`: "
      "rectified images (`image_rect`, `image_rect_color`), P's left 3x3 and no distortion"),
    P("code_size", 0.0, "pose", "m", "side of the codes (outer corners of the symbol, without the quiet "
      "zone) that no `~code_sizes` pattern matches; 0 = unknown: no pose", rc=2, lo=0.0, hi=10.0),
    P("code_sizes", {}, "pose", "regex: m", "payload pattern (Python regex, full match) -> side; the first "
      "matching entry wins, e.g. `{\"dock_.*\": 0.20, \"shelf-[0-9]+\": 0.08}`"),
    P("refine_corners", True, "pose", "-", "before the pose, refit the corners to straight lines along the "
      "code's four outer edges (the reader's fourth corner is often a pixel or more off)"),
    P("publish_tf", True, "tf", "-", "broadcast a TF frame per code with a pose"),
    P("tf_frame_scope", "node", "tf", "-", "what the child frame name starts with, so that two nodes seeing "
      "the same code publish two frames: `node`: the node's name (`left/qrreader/qr_dock_7`), `frame`: the "
      "image's frame_id (`left_optical/qr_dock_7`), `none`: nothing (`qr_dock_7`, one name for every camera)",
      choices=(("node", "node name/"), ("frame", "image frame_id/"), ("none", "no scope"))),
    P("tf_frame_prefix", "qr_", "tf", "-", "child frame name prefix (after the scope)"),
    P("tf_frame_name", "payload", "tf", "-", "`payload`: prefix + payload with every character but letters, "
      "digits and `_` turned into `_` (64 at most; a name taken in the same frame gets `_<index>`); "
      "`index`: prefix + the code's index in the frame",
      choices=(("payload", "prefix + payload"), ("index", "prefix + index"))),
    P("publish_barcode", False, "zbar", "-", "publish `barcode` (`barcode_reader_node`: `true`)"),
    P("throttle_repeated_barcodes", 0.0, "zbar", "s", "zbar_ros's parameter: a payload published at t is not "
      "published again before t + this (seeing it meanwhile does not extend it); 0 = every reading",
      rc=2, lo=0.0, hi=3600.0),
    P("publish_markers", False, "rviz", "-", "publish `~markers`"),
    P("marker_lifetime", 0.0, "rviz", "s", "marker lifetime; 0 = until the next array replaces them"),
    P("diagnostic_period", 1.0, "logging", "s", "diagnostic_updater's own parameter (not in the YAML)",
      node=False),
]

NODE_PARAMS = [p for p in TABLE if p.node]
DEFAULTS = {p.name: p.default for p in NODE_PARAMS}
DETECTOR = tuple(p.name for p in NODE_PARAMS if p.reader)      # a change rebuilds the Reader
RECONFIGURE = [p for p in NODE_PARAMS if p.rc]


def reader_kwargs(params: dict) -> dict:
    """qrreader.Reader's keywords from the node's parameters ("automatic" values given as None)."""
    out = {}
    for p in NODE_PARAMS:
        if p.reader:
            value = params[p.name]
            if p.unset is not None and value == p.unset:
                if p.omit_unset:
                    continue          # the Reader's own default (e.g. the effort's deadline)
                value = None
            out[p.name] = value
    return out


def odd_window(window: int) -> int:
    """~window as the Reader takes it: 0 stays 0 (automatic); otherwise the next odd value, at least 3."""
    window = int(window)
    if window <= 0:
        return 0
    return max(3, window | 1)


def make_reader(params: dict):
    """The qrreader.Reader of the node's parameters (the node's, and dynamic_reconfigure's rebuilds)."""
    import qrreader   # here, not at the top: cfg/QRReader.cfg runs this file at build time, stdlib only

    return qrreader.Reader(**reader_kwargs(dict(params, window=odd_window(params["window"]))))


def check_choices(params: dict) -> None:
    """ValueError naming the parameter when a string parameter is not one of its choices."""
    for p in NODE_PARAMS:
        if p.choices and params.get(p.name) not in [c for c, _ in p.choices]:
            allowed = " or ".join(repr(c) for c, _ in p.choices)
            raise ValueError(f"~{p.name} must be {allowed}, got {params.get(p.name)!r}")


def _yaml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return json.dumps(v)       # JSON scalars and {} are YAML


def render_yaml() -> str:
    lines = ["# Private parameters of qrreader_node (loaded by launch/qrreader.launch; any of them can be",
             "# overridden there). Generated from src/qrreader/ros/params.py (python -m qrreader.ros.params",
             "# --write); the node's built-in defaults are the same values (test/ros/test_config.py)."]
    for group, title in GROUPS.items():
        rows = [p for p in NODE_PARAMS if p.group == group]
        if not rows:
            continue
        lines += ["", f"# {title}"]
        for p in rows:
            head = f"{p.name}: {_yaml_value(p.default)}"
            unit = "" if p.unit == "-" else f"[{p.unit}] "
            text = (unit + p.text).replace("`", "")
            wrapped = textwrap.wrap(text, 78)
            lines.append(f"{head:<26}  # {wrapped[0]}")
            lines += [f"{'':<26}  # {w}" for w in wrapped[1:]]
    return "\n".join(lines) + "\n"


def _md_value(v) -> str:
    if isinstance(v, bool):
        return "`true`" if v else "`false`"
    if v == "":
        return '`""`'
    return f"`{v}`" if not isinstance(v, dict) else f"`{json.dumps(v)}`"


README_BEGIN = "<!-- parameter table: generated from src/qrreader/ros/params.py -->"
README_END = "<!-- end of the parameter table -->"


def render_readme_table() -> str:
    rows = [README_BEGIN, "| name | default | unit | reconfigurable | meaning |", "|---|---|---|---|---|"]
    for p in TABLE:
        rc = {1: "yes (rebuilds the reader)", 2: "yes"}.get(p.rc, "-")
        rows.append(f"| `~{p.name}` | {_md_value(p.default)} | {p.unit} | {rc} | {p.text} |")
    return "\n".join(rows + [README_END])


def replace_readme_table(readme: str) -> str:
    start, end = readme.index(README_BEGIN), readme.index(README_END) + len(README_END)
    return readme[:start] + render_readme_table() + readme[end:]


def main(argv=None) -> int:
    from pathlib import Path

    root = Path(__file__).resolve().parents[3]
    args = sys.argv[1:] if argv is None else argv
    if args != ["--write"]:
        print(render_yaml(), end="")
        print(render_readme_table())
        return 0
    (root / "config" / "qrreader.yaml").write_text(render_yaml())
    readme = root / "README.md"
    readme.write_text(replace_readme_table(readme.read_text()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
