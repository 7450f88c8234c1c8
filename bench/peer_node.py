#!/usr/bin/env python3
"""A benchmark-only peer of qrreader_node (issue 30): the rospy node a user could write instead, in ~30 lines,
calling zxing-cpp (or pyzbar) on each frame. It reads `image` and publishes qrreader/QRCodeArray on `qr_codes`
with the image's header, so that bench.throughput measures it exactly as it measures our node.

    python -m bench.peer_node __name:=zxing image:=/camera/image_raw [_reader:=zxingcpp|pyzbar]
"""
from __future__ import annotations

import cv2
import rospy
from cv_bridge import CvBridge
from geometry_msgs.msg import Point
from sensor_msgs.msg import Image

from qrreader.msg import QRCode, QRCodeArray


def zxing_reader():
    import zxingcpp

    def read(grey):
        for b in zxingcpp.read_barcodes(grey, formats=zxingcpp.BarcodeFormat.QRCode):
            p = b.position
            yield b.text, bytes(b.bytes), [(q.x, q.y) for q in (p.top_left, p.top_right, p.bottom_right, p.bottom_left)]
    return read


def zbar_reader():
    from pyzbar import pyzbar

    def read(grey):
        for s in pyzbar.decode(grey, symbols=[pyzbar.ZBarSymbol.QRCODE]):
            yield s.data.decode("utf-8", "replace"), s.data, [(p.x, p.y) for p in s.polygon[:4]]
    return read


def main():
    rospy.init_node("qr_peer")
    read = {"zxingcpp": zxing_reader, "pyzbar": zbar_reader}[rospy.get_param("~reader", "zxingcpp")]()
    bridge = CvBridge()
    pub = rospy.Publisher("qr_codes", QRCodeArray, queue_size=10)

    def on_image(msg):
        img = bridge.imgmsg_to_cv2(msg)
        grey = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_RGB2GRAY if msg.encoding == "rgb8"
                                                       else cv2.COLOR_BGR2GRAY)
        out = QRCodeArray(header=msg.header)
        for text, data, corners in read(grey):
            out.codes.append(QRCode(text=text, data=data, corners=[Point(x, y, 0) for x, y in corners]))
        pub.publish(out)

    rospy.Subscriber("image", Image, on_image, queue_size=1, buff_size=2 ** 24)
    rospy.spin()


if __name__ == "__main__":
    main()
