"""Published reference figures, shown next to the measured ones when a set/category matches (name AND image count).

Sources: the READMEs of the sets in ../shared/data (which cite the upstream test files and write-ups).
"""

# images that must decode at rotation 0/90/180/270 (maintainers' lower bounds, "normal" mode);
# key: (set folder, category) -> (number of images the anchor refers to, (r0, r90, r180, r270), who)
MIN_PASS = {
    ("zxing_java_qrcode", "qrcode-1"): (20, (17, 14, 17, 14), "zxing"),
    ("zxing_java_qrcode", "qrcode-2"): (35, (32, 30, 31, 31), "zxing"),
    ("zxing_java_qrcode", "qrcode-3"): (42, (38, 39, 36, 39), "zxing"),
    ("zxing_java_qrcode", "qrcode-4"): (48, (36, 35, 35, 35), "zxing"),
    ("zxing_java_qrcode", "qrcode-5"): (19, (19, 19, 19, 19), "zxing"),
    ("zxing_java_qrcode", "qrcode-6"): (15, (15, 14, 13, 14), "zxing"),
    ("zxing_java_qrcode", "multi-qrcode-1"): (2, (2, 2, 2, 2), "ZXing.Net"),
    ("zxingcpp_qrcode", "qrcode-1"): (8, (8, 8, 8, 8), "zxing-cpp"),
    ("zxingcpp_qrcode", "qrcode-2"): (56, (50, 51, 50, 50), "zxing-cpp"),
    ("zxingcpp_qrcode", "qrcode-3"): (18, (18, 18, 18, 18), "zxing-cpp"),
    ("zxingcpp_qrcode", "qrcode-4"): (24, (15, 15, 15, 15), "zxing-cpp"),
    ("zxingcpp_qrcode", "qrcode-5"): (16, (16, 16, 16, 16), "zxing-cpp"),
    ("zxingcpp_qrcode", "qrcode-6"): (15, (15, 15, 15, 15), "zxing-cpp"),
    ("zxingcpp_qrcode", "microqrcode-1 [MicroQRCode]"): (16, (15, 14, 14, 15), "zxing-cpp"),
    ("zxingcpp_qrcode", "rmqrcode-1 [rMQRCode]"): (3, (2, 2, 2, 2), "zxing-cpp"),
}
ROT_INDEX = {0: 0, 90: 1, 180: 2, 270: 3}

# Detection rate in % on the FULL BoofCV v3 set (536 images; this repository's dev half has about half of them),
# Dynamsoft/xulihang 2021 write-up, rule IoU > 0 (not the > 0.1 rule used here): indicative only.
BOOFCV_V3_PUBLISHED = {
    # category: (BoofCV pyboof 0.36.1, ZBar pyzbar 0.1.8, ZXing 3.4.1)
    "blurred": (40, 38.46, 23.08), "bright_spots": (23.71, 19.59, 21.65), "brightness": (78.82, 51.76, 54.12),
    "close": (77.5, 12.5, 5), "curved": (50, 35, 30), "damaged": (16.28, 25.58, 20.93),
    "glare": (32.08, 35.85, 20.75), "high_version": (40.54, 27.03, 5.41), "lots": (99.76, 18.1, 82.86),
    "monitor": (64.71, 0, 0), "nominal": (89.74, 66.67, 51.28), "noncompliant": (3.85, 50, 19.23),
    "pathological": (43.48, 65.22, 34.78), "perspective": (82.86, 42.86, 37.14), "rotations": (96.99, 49.62, 42.86),
    "shadows": (85, 90, 65),
}
BOOFCV_V3_PUBLISHED_COLUMNS = ("BoofCV", "ZBar", "ZXing")


def min_pass(set_name: str, group: str, n_images: int):
    a = MIN_PASS.get((set_name, group))
    if a is None or a[0] != n_images:
        return None
    return a


def boofcv_published(set_name: str, group: str):
    if not set_name.startswith("boofcv_qr_v3"):
        return None
    return BOOFCV_V3_PUBLISHED.get(group)
