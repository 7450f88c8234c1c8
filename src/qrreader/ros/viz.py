"""What the node shows people: the debug image (OpenCV drawing) and rviz markers."""
from __future__ import annotations

import cv2
import numpy as np

SHIFT = 4                     # cv2 drawing with 1/16 px precision
_CORNER_NAMES = ("TL", "TR", "BR", "BL")
_CORNER_COLOURS = ((0, 0, 255), (0, 200, 0), (255, 0, 0), (0, 200, 255))   # BGR: red, green, blue, yellow


def _pt(p):
    """Pixel-edge coordinates -> cv2's fixed-point pixel-centre coordinates."""
    return (int(round((p[0] - 0.5) * (1 << SHIFT))), int(round((p[1] - 0.5) * (1 << SHIFT))))


def draw_debug(image: np.ndarray, codes, poses, camera=None) -> np.ndarray:
    """A BGR copy of the frame with, per code, its quad (green; orange when it has no pose), its corners
    labelled TL/TR/BR/BL in the code's order, its text, and its pose axes (x red, y green, z blue;
    half the code's side long) when it has one. `poses`: per code (Pose, side) or None."""
    if image.ndim == 2:
        out = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    elif image.shape[2] == 4:
        out = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    else:
        out = image.copy()
    scale = max(out.shape[:2]) / 1000.0
    thick = max(1, int(round(2 * scale)))
    font = max(0.4, 0.6 * scale)
    for code, pose in zip(codes, poses):
        corners = np.asarray(code.corners, float).reshape(4, 2)
        quad = np.array([_pt(p) for p in corners], np.int32)
        colour = (0, 255, 0) if pose is not None else (0, 165, 255)
        cv2.polylines(out, [quad], True, colour, thick, cv2.LINE_AA, SHIFT)
        for i, p in enumerate(corners):
            cv2.circle(out, _pt(p), int(round(max(3, 5 * scale) * (1 << SHIFT))), _CORNER_COLOURS[i], -1,
                       cv2.LINE_AA, SHIFT)
            x, y = int(p[0]) + 4, int(p[1]) - 4
            cv2.putText(out, _CORNER_NAMES[i], (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.8 * font,
                        _CORNER_COLOURS[i], thick, cv2.LINE_AA)
        label = code.text if len(code.text) <= 40 else code.text[:37] + "..."
        if pose is not None:
            p, side = pose
            label += f"  z={p.tvec[2]:.2f} m"
        org = (int(corners[:, 0].min()), int(corners[:, 1].max()) + int(22 * max(scale, 0.7)))
        cv2.putText(out, label, org, cv2.FONT_HERSHEY_SIMPLEX, font, (0, 0, 0), thick + 2, cv2.LINE_AA)
        cv2.putText(out, label, org, cv2.FONT_HERSHEY_SIMPLEX, font, colour, thick, cv2.LINE_AA)
        if pose is not None and camera is not None:
            p, side = pose
            try:
                cv2.drawFrameAxes(out, camera.K, camera.D, p.rvec, p.tvec, side / 2.0, thick + 1)
            except cv2.error:
                pass
    return out


def markers(codes_msg, header, lifetime: float = 0.0):
    """visualization_msgs/MarkerArray for one QRCodeArray: DELETEALL, then per code with a pose a thin
    cube (the code, in its own frame) and its text above it. Namespace "qrreader", ids 2i and 2i+1."""
    import rospy
    from visualization_msgs.msg import Marker, MarkerArray

    out = MarkerArray()
    clear = Marker(action=Marker.DELETEALL)
    clear.header = header
    clear.ns = "qrreader"
    out.markers.append(clear)
    for i, code in enumerate(codes_msg.codes):
        if not code.pose_valid:
            continue
        side = code.side_length
        cube = Marker(type=Marker.CUBE, action=Marker.ADD, ns="qrreader", id=2 * i)
        cube.header = header
        cube.pose = code.pose.pose
        cube.scale.x = cube.scale.y = side
        cube.scale.z = max(side * 0.02, 0.001)
        cube.color.r, cube.color.g, cube.color.b, cube.color.a = 0.1, 0.9, 0.2, 0.7
        cube.lifetime = rospy.Duration(lifetime)
        text = Marker(type=Marker.TEXT_VIEW_FACING, action=Marker.ADD, ns="qrreader", id=2 * i + 1)
        text.header = header
        text.pose = _offset(code.pose.pose, 0.0, 0.65 * side, 0.0)
        text.scale.z = max(side * 0.2, 0.01)
        text.color.r = text.color.g = text.color.b = text.color.a = 1.0
        text.text = code.text
        text.lifetime = rospy.Duration(lifetime)
        out.markers += [cube, text]
    return out


def _offset(pose, x, y, z):
    """The pose moved by (x, y, z) in its own frame."""
    from geometry_msgs.msg import Pose

    from qrreader.pose import quaternion_to_rotation

    q = pose.orientation
    R = quaternion_to_rotation([q.x, q.y, q.z, q.w])
    d = R @ np.array([x, y, z])
    out = Pose()
    out.orientation = pose.orientation
    out.position.x, out.position.y, out.position.z = pose.position.x + d[0], pose.position.y + d[1], \
        pose.position.z + d[2]
    return out
