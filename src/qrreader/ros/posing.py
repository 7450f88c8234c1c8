"""The node's poses: qrreader.pose on each code of a frame, into the QRCode messages and TF transforms.

TF child frames are scoped (~tf_frame_scope, README "Pose and TF frames"): two nodes that see the same
code publish two frames, each with one parent, instead of one frame whose parent flips between their
cameras (test_extras.py test_two_nodes_publish_distinct_tf_frames).
"""
from __future__ import annotations

from geometry_msgs.msg import Point

from qrreader import pose
from qrreader.geometry import diagonal_intersection


def frame_scope(node, header) -> str:
    """The child frame names' leading part: the node's name, the image's frame_id, or nothing."""
    scope = node.params["tf_frame_scope"]
    if scope == "frame":
        return header.frame_id.strip("/") + "/" if header.frame_id.strip("/") else ""
    return node.tf_scope


def fill_poses(node, codes, out, image, header):
    """Fills the pose fields of out.codes; returns per code (Pose, side) or None."""
    poses = [None] * len(codes)
    camera = node.camera
    if camera is None or not codes or not node.sizes.any:
        return poses
    h, w = image.shape[:2]
    if not camera.fits(w, h):
        node.warn_once("size", "qrreader: camera_info is for %dx%d images, the frames are %dx%d: no poses",
                       camera.width, camera.height, w, h, throttle=30.0)
        return poses
    if camera.frame_id and header.frame_id and camera.frame_id != header.frame_id:
        node.warn_once("frame", "qrreader: camera_info frame %r differs from the image's %r (using it anyway)",
                       camera.frame_id, header.frame_id)
    p = node.params
    grey = image if p["refine_corners"] else None
    names = pose.frame_names([c.text for c in codes], frame_scope(node, header) + p["tf_frame_prefix"],
                             p["tf_frame_name"])
    for i, (code, m) in enumerate(zip(codes, out.codes)):
        side = node.sizes(code.text)
        if side <= 0:
            continue
        found = pose.code_pose(code, side, camera, grey)
        if found is None:
            continue
        poses[i] = (found, side)
        m.pose_valid = True
        m.side_length = side
        pp = m.pose.pose
        pp.position.x, pp.position.y, pp.position.z = (float(v) for v in found.tvec)
        pp.orientation.x, pp.orientation.y, pp.orientation.z, pp.orientation.w = (float(v) for v in
                                                                                  found.quaternion)
        m.pose.covariance = [float(v) for v in found.covariance.ravel()]
        if found.corners is not None:
            # the corners the pose was fitted to, refined on the code's edges: the reader's fourth corner has no
            # finder and can be pixels off (test_extras.py: 3.4 px on a tilted render)
            m.corners = [Point(float(x), float(y), 0.0) for x, y in found.corners]
            cx, cy = diagonal_intersection(found.corners)
            m.center = Point(float(cx), float(cy), 0.0)
        if node.tf is not None and header.frame_id:
            m.child_frame_id = names[i]
    return poses


def transform(m, header):
    from geometry_msgs.msg import TransformStamped

    t = TransformStamped()
    t.header.stamp = header.stamp
    t.header.frame_id = header.frame_id
    t.child_frame_id = m.child_frame_id
    p = m.pose.pose
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = \
        p.position.x, p.position.y, p.position.z
    t.transform.rotation = p.orientation
    return t
