"""The lab's controls, grouped as a student thinks: camera, pose, distortion, data, method, display.

:func:`build_controls` adds them to the current container of one browser's GUI
and returns their handles. Each callback is tiny: it reads its handle's live
value and replaces one field of the lab's state (``lab.update``) or calls one
named action of the lab (reset, random camera, scene, upload, experiment).
Programmatic changes (``handle.value = x`` in :func:`sync_controls`) also fire
callbacks, with ``event.client`` None; those are ignored, so syncing never
feeds back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from app import url_state
from app.lab.state import (
    IMAGE_SIZES,
    LOSSES,
    MIRRORS,
    POINT_SOURCE_LABELS,
    RADIAL_CENTERS,
    RANGES,
    RESIDUAL_SCALES,
    LabState,
)
from app.viser_private import stop_cross_client_sync
from calib.parameters import MAX_KAPPA_TERMS

__all__ = ["Controls", "LabActions", "build_controls", "sync_controls", "show_method_options",
           "show_data_mode",
           "show_setting",
           "size_label", "SYNTHETIC_ONLY", "POINT_SOURCE_LABELS", "DATA_MODE_NOTE"]

# The controls a points file makes meaningless (they shape the synthetic camera and its image):
# disabled in data mode, back when the file is dropped.
SYNTHETIC_ONLY = ("alpha", "beta", "theta_deg", "u0", "v0", "azimuth_deg", "elevation_deg",
                  "distance_mm", "roll_deg", "kappa1", "kappa2", "kappa3", "sigma_px", "seed",
                  "outlier_fraction", "points_source")
DATA_MODE_NOTE = ("**Calibrating from the points file.** The synthetic camera, its pose, "
                  "distortion, noise, outliers, rig depth, photograph and scene do nothing now "
                  "and are disabled; untick *use the points file* to get them back.")
# viser 1.1.1 disables a slider's track but not the number box beside it: grey it out and out of
# reach too.
_DISABLED_SLIDER_CSS = (".mantine-Slider-root:has([aria-disabled='true']) + div input { "
                        "pointer-events: none; opacity: 0.45; background: #eee; }")
_RADIAL_CENTER_HINT = ("where eq. (17) measures d from: the image center, the homogeneous "
                       "estimate's (u0, v0), or a point you give")


class LabActions(Protocol):
    """What the controls may ask of a lab (see :class:`app.browser_lab.BrowserLab`)."""

    def update(self, **changes) -> None: ...
    def reset(self) -> None: ...
    def random_camera(self) -> None: ...
    def choose_scene(self, name: str) -> None: ...
    def load_upload(self, name: str, content: bytes) -> None: ...
    def set_use_file(self, flag: bool) -> None: ...
    def apply_setting(self, text: str) -> None: ...
    def act(self, action) -> None: ...


@dataclass
class Controls:
    """Handles of one lab's controls."""

    inputs: dict[str, object] = field(default_factory=dict)  # state field -> input handle
    size: object = None  # image size dropdown (two fields)
    scene: object = None
    method: object = None
    distortion_terms: object = None
    loss: object = None  # refine's robust loss (shown for refine)
    points_used: object = None
    reset: object = None
    random: object = None
    upload: object = None
    use_file: object = None
    file_status: object = None
    rig_depth: object = None  # a slider in percent; the state holds 0..1
    points_source: object = None
    radial_center: object = None
    mirror_world: object = None
    data_note: object = None
    setting: object = None  # the setting's text (url_state): shown, and pasted into
    setting_store: object = None  # writes it to the address and local storage


RESIDUAL_LABEL = "residual gain (20 = auto)"


def size_label(width_px: int, height_px: int) -> str:
    return f"{int(width_px)} x {int(height_px)}"


def _size_fields(label) -> dict:
    """The state's fields of an image size's label; a text that is no size goes on as it is.

    The boundary (:func:`app.lab.boundary.check_state`) refuses it with its line; nothing here
    raises.
    """
    width, sep, height = str(label).partition(" x ")
    if sep and width.isascii() and width.isdigit() and height.isascii() and height.isdigit():
        return {"width_px": int(width), "height_px": int(height)}
    return {"width_px": label, "height_px": label}


def _terms_field(text):
    """The kappa terms dropdown's text as q (1, 2 or 3); other texts as they are."""
    return {str(q): q for q in range(1, MAX_KAPPA_TERMS + 1)}.get(text, text)


def _slider(gui, label: str, name: str, state: LabState, hint: str):
    r = RANGES[name]
    return gui.add_slider(label, min=r.min, max=r.max, step=r.step,
                          initial_value=getattr(state, name), hint=hint)


def build_controls(gui, lab: LabActions, state: LabState, *, scenes: list[str], methods: list[str],
                   n_points: int) -> Controls:
    """Add the controls to ``gui``'s current container, bound to ``lab``."""
    c = Controls()
    gui.add_html(f"<style>{_DISABLED_SLIDER_CSS}</style>")
    gui.add_html(url_state.restore_html())  # first: it reads the address before anything is stored
    c.setting_store = gui.add_html("")
    c.reset = gui.add_button("Reset the camera", hint="the scene's own camera")
    c.random = gui.add_button("Random camera", hint="a random camera that sees the whole rig")
    with gui.add_folder("Camera intrinsics (eq. 4)"):
        for name, label, hint in (
            ("alpha", "alpha (px)", "focal length along u, pixels"),
            ("beta", "beta (px)", "focal length along v, pixels"),
            ("theta_deg", "theta (deg)", "angle between the image axes; 90: no skew"),
            ("u0", "u0 (px)", "principal point, u"),
            ("v0", "v0 (px)", "principal point, v"),
        ):
            c.inputs[name] = _slider(gui, label, name, state, hint)
        sizes = [size_label(w, h) for w, h in IMAGE_SIZES]
        current = size_label(state.width_px, state.height_px)
        c.size = gui.add_dropdown("image size", sizes if current in sizes else [current, *sizes],
                                  initial_value=current, hint="W x H pixels")
    with gui.add_folder("Pose: orbit about the rig"):
        for name, label, hint in (
            ("azimuth_deg", "azimuth (deg)", "turn about the rig's up axis"),
            ("elevation_deg", "elevation (deg)", "height above the rig's horizon"),
            ("distance_mm", "distance (mm)", "from the rig's center to the camera"),
            ("roll_deg", "roll (deg)", "turn about the optical axis"),
        ):
            c.inputs[name] = _slider(gui, label, name, state, hint)
    with gui.add_folder("Radial distortion (eq. 17)", expand_by_default=False):
        for p in (1, 2, 3):
            c.inputs[f"kappa{p}"] = _slider(
                gui, f"kappa{p}", f"kappa{p}", state,
                "lambda = 1 + sum kappa_p d^(2p); d in normalized coordinates")
    with gui.add_folder("Data"):
        c.scene = gui.add_dropdown("scene", scenes, initial_value=state.scene,
                                   hint="the calibration rig")
        c.rig_depth = gui.add_slider("rig depth (%)", min=0.0, max=100.0, step=1.0,
                                     initial_value=round(100 * state.rig_depth),
                                     hint="the rig as built (100 %) flattened toward its best "
                                          "plane (0 %: planar)")
        c.points_source = gui.add_dropdown("points from", list(POINT_SOURCE_LABELS.values()),
                                           initial_value=POINT_SOURCE_LABELS[state.points_source],
                                           hint="the exact projections, or the dots found in a "
                                                "rendered photograph")
        c.inputs["sigma_px"] = _slider(gui, "noise sigma (px)", "sigma_px", state,
                                       "Gaussian noise per coordinate")
        c.inputs["seed"] = gui.add_number("seed", int(state.seed), min=0, max=10**6, step=1,
                                          hint="another draw of the same noise")
        c.inputs["outlier_fraction"] = _slider(gui, "outlier fraction", "outlier_fraction", state,
                                               "points given a gross error of 5-50 px")
        c.points_used = gui.add_slider("points used", min=3, max=max(n_points, 4), step=1,
                                       initial_value=state.max_points or max(n_points, 4),
                                       hint="the first n visible points; the maximum uses them all")
        c.upload = gui.add_upload_button("Load a points file (X Y Z u v)", icon=None,
                                         mime_type="text/*",
                                         hint="one 'X Y Z u v' a line, mm and pixels; "
                                              "'#' starts a comment")
        c.use_file = gui.add_checkbox("use the points file", bool(state.use_file), disabled=True,
                                      hint="calibrate from the loaded file instead of the "
                                           "synthetic scene")
        c.mirror_world = gui.add_dropdown("mirror world axis", list(MIRRORS),
                                          initial_value=state.mirror_world,
                                          hint="negate one world axis of the file's points "
                                               "(a left-handed rig)")
        c.file_status = gui.add_markdown("No points file loaded.")
        c.data_note = gui.add_markdown(DATA_MODE_NOTE, visible=bool(state.use_file))
    with gui.add_folder("Method"):
        c.method = gui.add_dropdown("method", methods,
                                    initial_value=state.method if state.method in methods
                                    else methods[0])
        c.inputs["normalize"] = gui.add_checkbox(
            "Hartley normalization", bool(state.normalize),
            hint="center and scale points and pixels before solving")
        c.distortion_terms = gui.add_dropdown("kappa terms q", ["1", "2", "3"],
                                              initial_value=str(state.distortion_terms),
                                              hint="how many kappa a distortion method estimates")
        c.loss = gui.add_dropdown("robust loss", list(LOSSES), initial_value=state.loss,
                                  hint="refine: linear is least squares; huber, soft_l1 and cauchy "
                                       "down-weight residuals beyond 1 px (the CLI's --loss)",
                                  visible=False)  # shown for refine (show_method_options)
        c.radial_center = gui.add_dropdown("distortion center", list(RADIAL_CENTERS),
                                           initial_value=state.radial_center,
                                           hint=_RADIAL_CENTER_HINT,
                                           visible=False)  # shown for radial (show_method_options)
        for name, label in (("radial_center_u", "center u (px)"),
                            ("radial_center_v", "center v (px)")):
            c.inputs[name] = _slider(gui, label, name, state, "the given distortion center")
            c.inputs[name].visible = False  # shown when the center is given (show_method_options)
        c.inputs["image_axes"] = gui.add_dropdown(
            "image axes", ["v-down", "v-up"], initial_value=state.image_axes,
            hint="v-down: origin top-left; v-up: Figure 1.17's frame")
    with gui.add_folder("Display"):
        # The image's legend gives the gain drawn ("x 45 (auto)"): the control says its 20 is that
        # auto gain.
        c.inputs["residual_gain"] = _slider(gui, RESIDUAL_LABEL, "residual_gain", state,
                                            "the image view's residual vectors: 20 draws them at "
                                            "the legend's automatic gain, 40 twice as long")
        c.inputs["residual_scale"] = gui.add_dropdown(
            "residual scale", list(RESIDUAL_SCALES), initial_value=state.residual_scale,
            hint="auto: the median residual drawn about 25 px long, times the magnification; "
                 "fixed: the magnification alone, so more noise draws longer")
        c.inputs["show_rays"] = gui.add_checkbox("rays to the points", bool(state.show_rays))
    with gui.add_folder("Share this setting", expand_by_default=False):
        gui.add_markdown("The page's address holds this setting (after **?**): copy it to hand "
                         "out, and a reload keeps it. Or paste a setting here:")
        c.setting = gui.add_text(url_state.PASTE_LABEL, url_state.encode(state),
                                 hint="name=value pairs joined by &, as after ? in the address")
    _bind(c, lab)
    return c


def _bind(c: Controls, lab: LabActions) -> None:
    """Tiny callbacks: read the live value, replace a field or call one action.

    No callback converts a value in a way that can raise: what a browser sent
    goes to the lab's boundary (:mod:`app.lab.boundary`), which refuses what is
    not a value of its control with one line in the page. Each action runs
    through ``lab.act``: a browser can move a control before the rest of its
    page (and of the lab) exists, and the action then waits for it.
    """

    def field_setter(name, handle):
        # async: run on viser's event loop as the message arrives (microseconds: replace one field,
        # mark the lab dirty) rather than a hop through its thread pool for each message of a drag.
        async def cb(event) -> None:
            if event.client is None:  # a programmatic change (sync): not the user
                return
            value = handle.value  # of the control's type (app.viser_private.guard_gui_updates)
            lab.act(lambda: lab.update(**{name: value}))

        handle.on_update(cb)
        stop_cross_client_sync(handle)  # one browser's control: no copy for the others

    for name, handle in c.inputs.items():
        field_setter(name, handle)

    def user(fn):
        def cb(event) -> None:
            if event.client is not None:
                lab.act(fn)
        return cb

    def points_used() -> None:
        value = c.points_used.value  # NaN is not >= the maximum: it goes on, to be refused
        lab.update(max_points=0 if value >= c.points_used.max else value)

    c.size.on_update(user(lambda: lab.update(**_size_fields(c.size.value))))
    c.scene.on_update(user(lambda: lab.choose_scene(str(c.scene.value))))
    c.method.on_update(user(lambda: lab.update(method=str(c.method.value))))
    c.distortion_terms.on_update(
        user(lambda: lab.update(distortion_terms=_terms_field(c.distortion_terms.value))))
    c.loss.on_update(user(lambda: lab.update(loss=str(c.loss.value))))
    c.points_used.on_update(user(points_used))
    c.use_file.on_update(user(lambda: lab.set_use_file(bool(c.use_file.value))))
    c.rig_depth.on_update(user(lambda: lab.update(rig_depth=c.rig_depth.value / 100.0)))
    sources = {label: name for name, label in POINT_SOURCE_LABELS.items()}
    c.points_source.on_update(user(lambda: lab.update(
        points_source=sources.get(str(c.points_source.value), str(c.points_source.value)))))
    c.radial_center.on_update(user(lambda: lab.update(radial_center=str(c.radial_center.value))))
    c.mirror_world.on_update(user(lambda: lab.update(mirror_world=str(c.mirror_world.value))))
    c.setting.on_update(user(lambda: lab.apply_setting(str(c.setting.value))))
    c.reset.on_click(user(lab.reset))
    c.random.on_click(user(lab.random_camera))
    c.upload.on_upload(
        lambda event: lab.act(lambda: lab.load_upload(c.upload.value.name, c.upload.value.content)))


def sync_controls(c: Controls, state: LabState, *, n_points: int | None = None) -> None:
    """Show ``state`` in the controls (after reset, random camera, a scene or a file)."""
    for name, handle in c.inputs.items():
        value = getattr(state, name)
        if handle.value != value:
            handle.value = value
    label = size_label(state.width_px, state.height_px)
    if label not in c.size.options:
        c.size.options = [label, *c.size.options]
    if label not in c.size.options:  # a points file's own size (its comment, or its extent)
        c.size.options = [label, *(size_label(w, h) for w, h in IMAGE_SIZES)]
    if c.size.value != label:
        c.size.value = label
    if c.scene.value != state.scene:
        c.scene.value = state.scene
    if c.method.value != state.method and state.method in c.method.options:
        c.method.value = state.method
    if c.distortion_terms.value != str(state.distortion_terms):
        c.distortion_terms.value = str(state.distortion_terms)
    if c.loss is not None and c.loss.value != state.loss:
        c.loss.value = state.loss
    if n_points is not None and c.points_used.max != max(n_points, 4):
        c.points_used.max = max(n_points, 4)
    want = state.max_points or c.points_used.max
    if c.points_used.value != want:
        c.points_used.value = want
    if c.use_file.value != state.use_file:
        c.use_file.value = state.use_file
    for handle, value in ((c.rig_depth, round(100 * state.rig_depth)),
                          (c.points_source,
                           POINT_SOURCE_LABELS.get(state.points_source, state.points_source)),
                          (c.radial_center, state.radial_center),
                          (c.mirror_world, state.mirror_world)):
        if handle.value != value:
            handle.value = value
    show_data_mode(c, bool(state.use_file))


def show_setting(c: Controls, state: LabState, view: dict | None = None) -> None:
    """The setting's text (``view``: the page's part) in its box, the address and local storage,
    when changed."""
    text = url_state.encode(state, view)
    if c.setting.value != text:
        c.setting.value = text
    html = url_state.store_html(text)
    if c.setting_store.content != html:
        c.setting_store.content = html


def show_data_mode(c: Controls, use_file: bool) -> None:
    """Disable the controls a points file makes meaningless (with a line saying why), or enable
    them."""
    handles = [c.inputs[n] for n in SYNTHETIC_ONLY if n in c.inputs]
    handles += [c.rig_depth, c.points_source, c.scene, c.reset, c.random]
    for handle in handles:
        if handle is not None and handle.disabled != use_file:
            handle.disabled = use_file
    if c.data_note is not None and c.data_note.visible != use_file:
        c.data_note.visible = use_file

def show_method_options(c: Controls, names: tuple[str, ...]) -> None:
    """Show only the options the current method takes (``LabResult.method_options``).

    radial's distortion center: the choice whenever the method takes one (its
    ``center_from`` or ``center``), the point's u, v only when it is given.
    """
    takes_center = "center_from" in names or "center" in names
    for handle, visible in ((c.inputs["normalize"], "normalize" in names),
                            (c.distortion_terms, "distortion_terms" in names),
                            (c.loss, "loss" in names),
                            (c.radial_center, takes_center),
                            (c.inputs["radial_center_u"], "center" in names),
                            (c.inputs["radial_center_v"], "center" in names)):
        if handle is not None and handle.visible != visible:
            handle.visible = visible
