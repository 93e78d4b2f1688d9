"""The 3D view: the rig, its fiducials, the true and the recovered camera, the image they see.

Units: the world is in mm; viser's scene is drawn in metres (``MM``), which
keeps its default camera, grid and line widths sensible.

The true camera is drawn as the pyramid through the four image corners,
back-projected with its own K (line segments), so an off-center principal
point and skew show; viser's built-in frustum is symmetric. The recovered
camera is drawn the same way with its recovered K, R, t, in another colour.
The image the camera sees lies on its image plane (``image_depth`` in front
of the center); the quad is the rectangle spanned by the image's axes, which
with skew (theta != 90 deg) differs slightly from the sheared pyramid base.

The two cameras are named in the scene ("true camera" above its center,
"estimate" below its own) and drawn in the intro's colours: the true one dark
blue, the estimate orange and a little larger (``_ESTIMATE_SCALE``), so that
two cameras that agree are visibly two nested pyramids. When a scene or a
points file loads, the viewer's camera frames the rig (or the file's points)
and both cameras.

Per-scene things (mesh, fiducials' positions) are sent once per scene; each
update sends only the cameras, the fiducials' colours (when they change) and
the image plane's pose, size and dots. The geometry of a result (pyramids,
labels' positions, the image plane, its dots, the fiducials' colours, the
rays) is computed once however many browsers show it (:func:`_shared`: a
class's followers all show the lecturer's result), so each browser only
costs its messages.

Every node hangs under one root (``h.root``): a browser's own scene under
``/w`` on ``client.scene``; a class's shared scene under ``/class/w`` on the
server's scene (each message sent once for all browsers), which each browser
shows or hides with a frame of its own above it (:mod:`app.classroom.class_lab`).
"""

from __future__ import annotations

import functools
import weakref
from dataclasses import dataclass, field

import cv2
import numpy as np
import trimesh

from app.lab.result import LabResult
from calib.camera import Camera
from calib.distortion import normalizing_matrix
from scenes import Rig

from .style import RGB

__all__ = ["Scene3DHandles", "build", "update", "set_presentation", "frame_viewer", "frame",
           "framing_key", "set_shown", "pyramid_segments", "label_position", "LABELS"]

MM = 1e-3  # metres per millimetre: the scene is drawn in metres
# The image plane's picture (its frame): small, it is seen from afar.
_TEXTURE_W = 256
# The observed points on the image plane (about 0.2 m wide): small dots, as the 2 x 2 texels of a
# 256-texel-wide picture looked (viser draws 1.8 mm as blots that touch), lifted off the plane.
_DOT_SIZE_M = 0.0007
_DOT_LIFT_M = 0.001
# More dots than this on a plane this small are a blur (and 12 bytes each per update):
# an even subset.
_MAX_IMAGE_DOTS = 2500
_TEXTURE_BACKGROUND = (226, 234, 246)
# The pyramid's depth as a fraction of the camera's distance to the rig.
_PYRAMID_FRACTION = 0.28
_FIDUCIAL_SIZE_M = 0.005  # the Oulu dots have a 5 mm radius
_MAX_RAYS = 600  # more rays than this are a grey wall
# The estimate's pyramid is drawn this much deeper than the true one: equal cameras show as two.
_ESTIMATE_SCALE = 1.15
# Pyramid line widths in screen pixels (true camera, estimate), and in presentation mode.
_LINE_PX = {False: (4.0, 3.0), True: (7.0, 5.5)}
_LABEL_SCALE = {False: 1.4, True: 2.0}  # viser's screen em is 12 px: 17 and 24 px
_DEFAULT_FOV_RAD = np.radians(50.0)
# The words at the cameras (node name -> text); tests look for them.
LABELS = {"true": "true camera", "estimate": "estimate"}


# A result -> its geometry by name; an entry goes with its result.
_GEOMETRY: "weakref.WeakKeyDictionary[LabResult, dict]" = weakref.WeakKeyDictionary()


def _shared(result: LabResult, key, make):
    """``make()``, computed once per ``result`` and ``key`` for every browser
    that shows that result.

    The value must not be changed by its users: every browser gets the same object (its arrays
    are read-only: :func:`_frozen`).
    """
    cache = _GEOMETRY.get(result)
    if cache is None:
        cache = _GEOMETRY.setdefault(result, {})
    value = cache.get(key)
    if value is None:
        value = cache[key] = make()
    return value


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass
class Scene3DHandles:
    scene: object  # viser SceneApi (the client's)
    client: object | None = None  # the ClientHandle, to aim the viewer's camera
    nodes: dict = field(default_factory=dict)
    rig_key: object = None
    last_colors: np.ndarray | None = None
    image_size: tuple | None = None
    pyramid_colors: np.ndarray | None = None
    image_pose: tuple | None = None
    present: bool = False
    viewer_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))  # world -> viser (z up)
    framed_key: object = None
    rig: Rig | None = None  # the rig drawn (None for a points file)
    canvas_aspect: float = 0.8  # the 3D view's width / height, for framing (the
                                # page's layout sets it)
    root: str = "/w"  # the scene-tree name every node hangs under (a class's
                      # shared scene: "/class/w")

    def name(self, path: str) -> str:
        """A node's scene-tree name: ``path`` under this scene's root."""
        return f"{self.root}/{path}"

    @property
    def grid_name(self) -> str:
        """The floor's name: beside the root (it is in viser's frame, not the rotated world's)."""
        return f"{self.root.rsplit('/', 1)[0]}/grid"


def build(scene, client=None, present: bool = False, canvas_aspect: float = 0.8,
          root: str = "/w") -> Scene3DHandles:
    """The world frame (its axes) and the cameras' labels; :func:`update` fills in the rest.

    ``canvas_aspect`` is the 3D view's expected width / height, which the framing fits.
    ``scene`` is a browser's (``client.scene``, with ``client`` to aim its
    viewer) or the server's (``server.scene``: every browser gets the same
    messages once; a class's followers share it under ``root="/class/w"``,
    with no ``client`` to aim: :func:`frame` aims each one's viewer).
    """
    h = Scene3DHandles(scene, client, present=bool(present), canvas_aspect=float(canvas_aspect),
                       root=root)
    # Software WebGL (a classroom PC): no shadow-map pass and no environment map to sample per
    # pixel; the default lights show the rig's faces well enough
    # (``calib-lab bench --only browser``).
    scene.configure_default_lights(enabled=True, cast_shadow=False)
    scene.configure_environment_map(None)
    h.nodes["root"] = scene.add_frame(root, show_axes=False)
    h.nodes["axes"] = scene.add_frame(h.name("axes"), axes_length=0.1, axes_radius=0.002)
    # On the pyramids' bases (label_position): over the true one's top edge, under the
    # estimate's bottom edge.
    for key, anchor in (("true", "bottom-center"), ("estimate", "top-center")):
        h.nodes[f"label_{key}"] = scene.add_label(h.name(f"labels/{key}"), LABELS[key],
                                                 anchor=anchor, visible=False,
                                                 font_screen_scale=_LABEL_SCALE[h.present])
    return h


def set_presentation(h: Scene3DHandles, on: bool) -> None:
    """Thicker pyramid lines and larger labels (presentation mode), or the normal ones."""
    h.present = bool(on)
    for i, key in enumerate(("pyramid_true", "pyramid_estimate")):
        if key in h.nodes:
            h.nodes[key].thickness = _LINE_PX[h.present][i]
    for key in LABELS:
        h.nodes[f"label_{key}"].font_screen_scale = _LABEL_SCALE[h.present]
    if h.client is not None and h.rig is not None:  # the 3D view's width changed:
                                                    # frame the rig again
        _aim_viewer(h.client, h.rig, h.viewer_rotation, h.canvas_aspect)


def viewer_from_world(rig: Rig) -> np.ndarray:
    """The rotation from the rig's world frame to viser's (z up): rows e1, e2, up.

    The rig's ``up`` (e.g. -y for the Oulu-like rig) becomes viser's +z, its
    ``forward`` (made orthogonal to up) +x, so the grid is the floor.
    """
    up = np.asarray(rig.view["up"], float)
    up = up / np.linalg.norm(up)
    e1 = np.asarray(rig.view["forward"], float)
    e1 = e1 - (e1 @ up) * up
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(up, e1), up])


_MESHES: dict[tuple[str, int], trimesh.Trimesh] = {}


def _scaled_mesh(rig: Rig) -> trimesh.Trimesh:
    """The rig body in metres, light beige (cached per rig: every browser shares the conversion)."""
    key = (rig.name, id(rig.mesh))
    m = _MESHES.get(key)
    if m is None:
        m = rig.mesh.copy()
        m.apply_scale(MM)
        m.visual.face_colors = np.array([222, 214, 196, 255], np.uint8)
        _MESHES[key] = m
    return m


def _rig_nodes(h: Scene3DHandles, rig: Rig) -> None:
    key = (rig.name, id(rig))
    if h.rig_key == key:
        return
    s = h.scene
    from viser import transforms as tf

    A = viewer_from_world(rig)
    h.nodes["root"].wxyz = tuple(tf.SO3.from_matrix(A).wxyz)
    h.nodes["mesh"] = s.add_mesh_trimesh(h.name("rig/body"), _scaled_mesh(rig))
    pts = (rig.points_world_mm + 2.0 * rig.normals_world) * MM  # just off the face,
                                                                # so they are not hidden
    h.nodes["fiducials"] = s.add_point_cloud(h.name("rig/fiducials"), pts.astype(np.float32),
                                            colors=np.tile(np.array(RGB["observed"], np.uint8),
                                                           (len(pts), 1)),
                                            point_size=_FIDUCIAL_SIZE_M, point_shape="circle",
                                            precision="float32")
    h.last_colors = None
    # The floor: a grid under the rig, in viser's frame (z up).
    floor = float(np.min(rig.points_world_mm @ A[2])) * MM
    h.nodes["grid"] = s.add_grid(h.grid_name, width=2.0, height=2.0, plane="xy", cell_size=0.05,
                                 section_size=0.25, position=(0.0, 0.0, floor), shadow_opacity=0.0)
    h.rig_key = key
    h.rig = rig
    h.viewer_rotation = A
    if h.client is not None:
        _aim_viewer(h.client, rig, A, h.canvas_aspect)


def _aim_viewer(client, rig: Rig, A: np.ndarray, canvas_aspect: float) -> None:
    """Look over the default camera's shoulder at the rig, framing the rig and the
    camera's pyramid."""
    from calib.rotation import pose_from_orbit

    v = rig.view
    target = np.asarray(v["target_mm"], float)
    R, t = pose_from_orbit(target, v["azimuth_deg"], v["elevation_deg"], v["distance_mm"], 0.0,
                           up_world=v["up"], forward_world=v["forward"])
    center = -R.T @ t
    up = A[2]
    # From behind the camera, lifted and a little to its right: the pyramid, its
    # image and the rig show.
    direction = (center - target) / np.linalg.norm(center - target) + 0.45 * up + 0.45 * R[0]
    seen = np.vstack([rig.points_world_mm, center, center + _PYRAMID_FRACTION * (target - center)])
    frame_viewer(client, seen @ A.T * MM, A @ direction, canvas_aspect)


def _fov_rad(client) -> float:
    """The viewer's vertical field of view (radians); viser's default before the browser says."""
    try:
        return float(client.camera.fov) or _DEFAULT_FOV_RAD
    except (AssertionError, AttributeError):  # no camera message yet
        return _DEFAULT_FOV_RAD


def frame_viewer(client, points_m: np.ndarray, direction: np.ndarray, canvas_aspect: float) -> None:
    """Aim the viewer from ``direction`` at ``points_m`` (viser's frame, metres) so
    that all of them show.

    The points' bounding sphere (center c, radius r) fits in the narrower of
    the vertical field of view phi_v and the horizontal one,
    phi_h = 2 atan(aspect tan(phi_v / 2)): the distance is r / sin(phi / 2).
    """
    pts = np.asarray(points_m, float)
    c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    r = float(np.max(np.linalg.norm(pts - c, axis=1))) or 0.5
    fov_v = _fov_rad(client)
    fov_h = 2.0 * np.arctan(max(canvas_aspect, 0.2) * np.tan(fov_v / 2.0))
    distance = 1.05 * r / np.sin(min(fov_v, fov_h) / 2.0)
    d = np.asarray(direction, float)
    d = d / (np.linalg.norm(d) or 1.0)
    client.camera.up_direction = (0.0, 0.0, 1.0)
    client.camera.position = tuple(c + distance * d)
    client.camera.look_at = tuple(c)


def pyramid_segments(camera: Camera, depth_mm: float) -> np.ndarray:
    """(9, 2, 3) segments in mm: center to the 4 corners, the 4 edges, the principal ray.

    A corner pixel (u, v) is back-projected with the camera's own K:
    X_cam = depth K^-1 (u, v, 1), X_world = R^-1 (X_cam - t). For a linear
    estimate R may be slightly non-orthonormal; its inverse is used as it is.
    """
    W, H = camera.width_px, camera.height_px
    X_cam = depth_mm * _rays_cam(camera, np.array([0.0, W, W, 0.0, camera.u0]),
                                 np.array([0.0, 0.0, H, H, camera.v0]))
    R_inv = np.linalg.inv(camera.R_cam_world)
    t = camera.t_cam_world_mm
    ends = np.empty((6, 3))
    ends[0] = -(R_inv @ t)  # the center, -R^-1 t
    ends[1:] = (X_cam - t) @ R_inv.T
    return ends[_PYRAMID_ENDS]


# pyramid_segments' (9, 2) ends among (center, the 4 corners, the principal point's ray at depth).
_PYRAMID_ENDS = np.array([[0, 1], [0, 2], [0, 3], [0, 4], [1, 2], [2, 3], [3, 4], [4, 1], [0, 5]])


def _rays_cam(camera: Camera, u_px: np.ndarray, v_px: np.ndarray) -> np.ndarray:
    """K^-1 (u, v, 1) for pixels (n,), as (n, 3) with z = 1: N (p - (u0, v0)),
    N = K[:2, :2]^-1 of eq. (18).

    One 2 x 2 product instead of a linear solve per call (the 3D view asks for three per update).
    """
    N = normalizing_matrix(camera.alpha, camera.beta, camera.theta)
    rays = np.ones((len(u_px), 3))
    rays[:, :2] = np.column_stack([u_px - camera.u0, v_px - camera.v0]) @ N.T
    return rays


@functools.lru_cache(maxsize=8)
def _blank_texture(tw: int, th: int) -> np.ndarray:
    """The empty image: a light blue-grey (the page is white) with a dark frame; the dots
    are drawn over it."""
    img = np.empty((th, tw, 3), np.uint8)
    img[:] = _TEXTURE_BACKGROUND
    cv2.rectangle(img, (0, 0), (tw - 1, th - 1), (40, 40, 40), 2)
    img.setflags(write=False)
    return img


def _texture(result: LabResult) -> np.ndarray:
    """The image plane's picture: the frame only (the same array while the image size stays)."""
    tw = _TEXTURE_W
    return _blank_texture(tw, max(1, int(round(tw * result.height_px / result.width_px))))


@functools.lru_cache(maxsize=256)
def _wxyz(R_bytes: bytes) -> tuple[float, float, float, float]:
    """viser's quaternion of R^T (camera to world) for R given as float64 bytes (the pose
    repeats while K moves)."""
    from viser import transforms as tf

    R = np.frombuffer(R_bytes).reshape(3, 3)
    return tuple(float(q) for q in tf.SO3.from_matrix(R.T).wxyz)


def label_position(key: str, segments: np.ndarray) -> np.ndarray:
    """Where a camera's label goes: the middle of its pyramid's top edge (true) or
    bottom edge (estimate).

    ``segments`` are :func:`pyramid_segments`' (9, 2, 3): segments 4-7 are
    the base's edges, starting with the one through the image's corners
    (0, 0) and (W, 0); with v down, that edge is the top of the picture and
    segment 6 its bottom. The base lies inside the framed view, so the words
    do not fall off the canvas's edge, and the two labels do not overlap
    when the cameras agree.
    """
    edge = segments[4] if key == "true" else segments[6]
    return edge.mean(axis=0)


def _pyramid(key: str, cam: Camera,
             depth_mm: float) -> tuple[np.ndarray, tuple[float, float, float]]:
    """A camera's pyramid in metres (float32, as sent) and its label's position."""
    segs = _frozen((pyramid_segments(cam, depth_mm) * MM).astype(np.float32))
    return segs, tuple(float(x) for x in label_position(key, segs))


def _camera_nodes(h: Scene3DHandles, result: LabResult, true_cam: Camera | None,
                  estimate: Camera | None, depth_mm: float) -> None:
    """The two pyramids (one line-segments node each: their widths differ) and their labels.

    The estimate's pyramid is ``_ESTIMATE_SCALE`` times deeper, so that it
    shows around the true one when they agree; its label sits under its
    center, the true camera's above its own.
    """
    for i, (key, cam, color, depth) in enumerate((
            ("true", true_cam, RGB["true_camera"], depth_mm),
            ("estimate", estimate, RGB["recovered_camera"], depth_mm * _ESTIMATE_SCALE))):
        node, label = h.nodes.get(f"pyramid_{key}"), h.nodes[f"label_{key}"]
        if cam is None:
            if node is not None:
                _show(node, False)
            _show(label, False)
            continue
        segs, position = _shared(result, ("pyramid", key, depth), lambda: _pyramid(key, cam, depth))
        if node is None:
            h.nodes[f"pyramid_{key}"] = h.scene.add_line_segments(
                h.name(f"cameras/{key}"), segs, colors=color, thickness=_LINE_PX[h.present][i],
                thickness_units="screen")
        else:
            if node.points is not segs and not np.array_equal(node.points, segs):  # a message only
                                                                                   # when it moved
                node.points = segs
            _show(node)
        if tuple(label.position) != position:
            label.position = position
        _show(label)


def _image_node(h: Scene3DHandles, result: LabResult, camera: Camera, depth_mm: float) -> None:
    """The image on the camera's image plane: a framed quad, and the observed points as dots on it.

    The quad's center is the image center back-projected to ``depth_mm``; its
    axes are the camera's x and y (down), its size W x H pixels at that
    depth. A pixel (u, v) lies at ((u - W/2) / W, (v - H/2) / H) of the
    quad's width and height from its center. The dots are a point cloud (a
    few KB per update, nothing to encode) instead of a picture re-encoded as
    JPEG on every update; the quad's picture (the frame) changes only with
    the image size.
    """
    pos, wxyz, width_m, height_m, dots = _shared(result, ("image", depth_mm),
                                                 lambda: _image_plane(result, camera, depth_mm))
    tex = _texture(result)
    node = h.nodes.get("image")
    pose = (tuple(pos), wxyz)
    if node is None:
        h.nodes["image"] = h.scene.add_image(h.name("true/image"), tex, width_m, height_m,
                                             format="jpeg", jpeg_quality=80, position=pose[0],
                                             wxyz=wxyz)
    else:  # every property assignment is a message: send only what changed
        if node.image is not tex:
            node.image = tex
        size = (width_m, height_m)
        if h.image_size != size:
            node.render_width, node.render_height = size
        if h.image_pose != pose:
            if h.image_pose is None or h.image_pose[0] != pose[0]:
                node.position = pose[0]
            if h.image_pose is None or h.image_pose[1] != wxyz:
                node.wxyz = wxyz
        _show(node)
    h.image_size = (width_m, height_m)
    h.image_pose = pose
    _image_dots(h, dots)


def _image_plane(result: LabResult, camera: Camera, depth_mm: float) -> tuple:
    """The image quad's center (m), its ``wxyz``, its width and height (m), and its
    dots (float32, m)."""
    W, H = camera.width_px, camera.height_px
    R = camera.R_cam_world
    center_cam = depth_mm * _rays_cam(camera, np.array([W / 2]), np.array([H / 2]))[0]
    pos = R.T @ (center_cam - camera.t_cam_world_mm) * MM
    # The image's x along the camera's x, its y along the camera's y (down): viser's image quad
    # shows the picture's top at its local -y, as OpenCV's frame wants.
    wxyz = _wxyz(np.ascontiguousarray(R, dtype=float).tobytes())
    width_m = W * depth_mm / camera.alpha * MM
    height_m = H * depth_mm / (camera.beta / np.sin(camera.theta)) * MM
    return tuple(pos), wxyz, width_m, height_m, _dots_on_plane(result, R, pos, width_m, height_m)


def _dots_on_plane(result: LabResult, R: np.ndarray, center_m: np.ndarray, width_m: float,
                   height_m: float) -> np.ndarray:
    """The observed points inside the image, on the image plane (just in front of
    the quad), float32 m.

    A pixel (u, v) lies at ((u / W - 1/2) width, (v / H - 1/2) height, -lift) in the camera's axes
    from the quad's center: R^T of that, the rows of R being the camera's axes in the world.
    """
    W, H = result.width_px, result.height_px
    p = np.asarray(result.observed_px, float).reshape(-1, 2)
    p = p[(p[:, 0] >= 0) & (p[:, 0] < W) & (p[:, 1] >= 0) & (p[:, 1] < H)]
    if len(p) > _MAX_IMAGE_DOTS:
        p = p[np.linspace(0, len(p) - 1, _MAX_IMAGE_DOTS).round().astype(int)]
    # As many dots in every update of a rig (its points, at most _MAX_IMAGE_DOTS), the last one
    # repeated (drawn twice, seen once): a count that changed (a point leaving the image) replaced
    # the node, three messages and a new point cloud instead of one update.
    capacity = min(len(result.rig.points_world_mm) if result.rig is not None else 0,
                   _MAX_IMAGE_DOTS)
    if 0 < len(p) < capacity:
        p = p[np.minimum(np.arange(capacity), len(p) - 1)]
    axes = R[:2] * np.array([[width_m / W], [height_m / H]])  # a pixel's step along u and v,
                                                              # in the world (m)
    # towards the camera's center, so the quad does not hide them
    origin = np.asarray(center_m) - 0.5 * (width_m * R[0] + height_m * R[1]) - _DOT_LIFT_M * R[2]
    return _frozen((p @ axes + origin).astype(np.float32))


def _image_dots(h: Scene3DHandles, pts: np.ndarray) -> None:
    """The image plane's dots (:func:`_dots_on_plane`)."""
    node = h.nodes.get("image_dots")
    if node is not None and len(node.points) == len(pts):
        node.points = pts
        _show(node)
        return
    if node is not None:
        node.remove()
    h.nodes["image_dots"] = h.scene.add_point_cloud(h.name("true/image_dots"), pts,
                                                    colors=RGB["observed"], point_size=_DOT_SIZE_M,
                                                    point_shape="circle", precision="float32")


def _show(node, visible: bool = True) -> None:
    if node.visible != visible:
        node.visible = visible


def _fiducial_colors(result: LabResult) -> np.ndarray:
    obs = result.observations
    n = len(obs.points_world_mm)
    c = np.tile(np.array(RGB["unused"], np.uint8), (n, 1))
    c[obs.outside] = RGB["outside"]
    c[obs.behind] = RGB["error"]
    if result.used_index is not None:
        c[result.used_index] = RGB["observed"]
    c[obs.outlier] = RGB["outlier"]
    return c


def update(h: Scene3DHandles, result: LabResult) -> None:
    rig, cam = result.rig, result.true_camera
    if rig is None or cam is None:  # a points file: no rig to draw; show the recovered camera only
        for key in ("mesh", "fiducials", "image", "image_dots", "rays"):
            if key in h.nodes:
                _show(h.nodes[key], False)
        h.rig_key = None
        h.rig = None
        est = result.derivation.estimate.camera if result.derivation is not None else None
        depth = (_PYRAMID_FRACTION * float(np.linalg.norm(est.t_cam_world_mm)) if est is not None
                 else 0.0)
        _camera_nodes(h, result, None, est, depth)
        _file_points(h, result)
        _frame_file(h, result, est)
        return
    if "file_points" in h.nodes:
        _show(h.nodes["file_points"], False)
    h.framed_key = None  # a file loaded again is framed again
    _rig_nodes(h, rig)
    _show(h.nodes["mesh"])
    _show(h.nodes["fiducials"])
    target = np.asarray(rig.view["target_mm"], float)
    depth = _PYRAMID_FRACTION * float(np.linalg.norm(cam.center_world_mm - target))
    _image_node(h, result, cam, depth)
    # The recovered camera with its own intrinsics; v-up estimates live in another image frame.
    est = None
    if result.derivation is not None and result.state.image_axes == "v-down":
        est = result.derivation.estimate.camera
    _camera_nodes(h, result, cam, est, depth)
    if result.observations is not None:
        colors = _shared(result, "colors", lambda: _frozen(_fiducial_colors(result)))
        if h.last_colors is not colors and (h.last_colors is None
                                            or not np.array_equal(colors, h.last_colors)):
            h.nodes["fiducials"].colors = colors
            h.last_colors = colors
    _rays(h, result, cam)


def _rays(h: Scene3DHandles, result: LabResult, cam: Camera) -> None:
    node = h.nodes.get("rays")
    if not result.state.show_rays or not len(result.points_world_mm):
        if node is not None:
            _show(node, False)
        return
    segs = _shared(result, "rays", lambda: _ray_segments(result, cam))
    if node is None:
        h.nodes["rays"] = h.scene.add_line_segments(h.name("true/rays"), segs,
                                                    colors=(120, 140, 190), thickness=1.0,
                                                    thickness_units="screen")
    else:
        node.points = segs
        _show(node)


def _ray_segments(result: LabResult, cam: Camera) -> np.ndarray:
    """Segments from the camera's center to (at most ``_MAX_RAYS`` of) the points, float32 m."""
    X = result.points_world_mm[:: max(1, len(result.points_world_mm) // _MAX_RAYS)]
    C = np.broadcast_to(cam.center_world_mm, X.shape)
    return _frozen((np.stack([C, X], axis=1) * MM).astype(np.float32))


def _file_points(h: Scene3DHandles, result: LabResult) -> None:
    pts = (np.asarray(result.points_world_mm, float) * MM).astype(np.float32)
    if not len(pts):
        return
    node = h.nodes.get("file_points")
    colors = np.tile(np.array(RGB["observed"], np.uint8), (len(pts), 1))
    if node is None or len(node.points) != len(pts) or not np.array_equal(node.points, pts):
        if node is not None:
            node.remove()
        h.nodes["file_points"] = h.scene.add_point_cloud(h.name("file/points"), pts, colors=colors,
                                                         point_size=_FIDUCIAL_SIZE_M,
                                                         point_shape="circle", precision="float32")
    else:
        _show(node)


def _frame_file(h: Scene3DHandles, result: LabResult, estimate: Camera | None) -> None:
    """Aim the viewer at a points file's points and its recovered camera, once per file
    (:func:`framing_key`)."""
    pts = np.asarray(result.points_world_mm, float)
    if not len(pts):
        return
    key = (result.source, len(pts), estimate is not None)
    if h.framed_key == key:
        return
    h.framed_key = key
    if h.client is not None:
        _frame_points(h.client, h.viewer_rotation, h.canvas_aspect, pts, estimate)


def _frame_points(client, A: np.ndarray, canvas_aspect: float, pts: np.ndarray,
                  estimate: Camera | None) -> None:
    """Aim the viewer at a file's points ``pts`` (mm) and its recovered camera.

    A file's world frame is its own (no rig says which way is up): the viewer
    looks from behind the recovered camera, lifted along viser's up, so that
    the points and the camera fit (:func:`frame_viewer`).
    """
    center = pts.mean(axis=0)
    seen = pts if estimate is None else np.vstack([pts, estimate.center_world_mm])
    away = (A @ (estimate.center_world_mm - center) if estimate is not None
            else np.array([1.0, -1.0, 0.0]))
    away = away / (np.linalg.norm(away) or 1.0) + np.array([0.0, 0.0, 0.45])
    frame_viewer(client, seen @ A.T * MM, away, canvas_aspect)


def framing_key(h: Scene3DHandles) -> object:
    """What the viewer is framed on after the last :func:`update`: the rig drawn,
    or the points file."""
    return ("rig", h.rig_key) if h.rig is not None else ("file", h.framed_key)


def frame(h: Scene3DHandles, client, canvas_aspect: float, result: LabResult) -> None:
    """Aim ``client``'s viewer at what ``h`` shows of ``result`` (after :func:`update`), as
    ``h``'s own client is.

    For a scene many browsers share (a class's): each one's viewer is its
    own, aimed once per :func:`framing_key` (its window's ``canvas_aspect``).
    """
    if h.rig is not None:
        _aim_viewer(client, h.rig, h.viewer_rotation, canvas_aspect)
        return
    pts = np.asarray(result.points_world_mm, float)
    if len(pts):
        est = result.derivation.estimate.camera if result.derivation is not None else None
        _frame_points(client, h.viewer_rotation, canvas_aspect, pts, est)


def set_shown(h: Scene3DHandles, visible: bool) -> None:
    """Show or hide everything ``h`` draws (its root and its floor): a follower
    hides its own scene."""
    for node in (h.nodes.get("root"), h.nodes.get("grid")):
        if node is not None:
            _show(node, visible)
