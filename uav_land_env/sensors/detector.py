"""The real tag detector: OpenCV's AprilTag (tag36h11) detection and one PnP over the bundle.

Pipeline per camera frame (``BundleDetector.measure``):

1. ``detect``: ``cv2.aruco.ArucoDetector`` with ``DICT_APRILTAG_36h11`` finds markers
   (corners refined with ``CORNER_REFINE_SUBPIX``); ids outside the bundle are dropped, and
   so is every copy of an id seen more than once (one of them is not our tag, and nothing
   says which).  ``refine_corners_by_edges`` then re-fits each marker's four edges as lines
   and intersects them: SUBPIX leaves the outer corners of a black square about 0.2 px
   inside it (0.45 px RMS on synthetic views), the edge fit about 0.1 px, which halves the
   range error.  Corners keep OpenCV's ArUco order, the order of
   ``TagBundleConfig.tag_corners_pad_m()``.  With distortion configured the corners are
   also undistorted to ideal pinhole pixels of ``CameraConfig``'s intrinsics.
2. ``estimate_pose``: ONE PnP over the corners of the detected bundle tags (object points
   from ``tag_corners_pad_m()``), leaving out tags below ``pose_min_edge_px`` while a larger
   one is in view.  The tag with the largest image area is solved with
   ``SOLVEPNP_IPPE_SQUARE``, which returns the two poses a planar square cannot tell apart;
   with two or more tags each of them seeds ``SOLVEPNP_ITERATIVE`` (Levenberg-Marquardt)
   over all corners.  Of the candidates whose pad faces the camera, the one with the lowest
   RMS reprojection error wins; when the other one fits almost as well (the flip ambiguity
   of a small or distant tag), the one whose pad normal is closer to the expected normal
   (the pad is level: world up seen through the estimated attitude) wins instead.  Fits
   above ``max_reprojection_error_px`` are rejected.
3. The camera-frame pose goes through the onboard chain of ``GeometricTagSensor``: camera
   to body with ``camera.R_body_camera`` and the mount offset, body to world with the ESTIMATED
   attitude, giving the tag observation block of ``tag_block``.

A single tag far away fixes its own tilt poorly (at 6 m an 8 deg tilt moves the corners of
the 18 px id 23 by 0.1 px); the 0.3 m lever arm from id 23 to the bundle origin turns that
into centimetres, mostly vertical.  The horizontal position, which the landing controller
uses, stays within a few centimetres.

IPPE_SQUARE frame
-----------------
OpenCV wants the square's corners at ``(-s/2, +s/2), (+s/2, +s/2), (+s/2, -s/2),
(-s/2, -s/2)`` in a marker frame whose x is marker-right and y marker-up; those are the
ArUco corners in ArUco order.  Our tags print marker-right along pad -y and marker-up along
pad +x, so ``p_marker = Rz(+90 deg) (p_pad - c_tag)`` and
``R_camera_pad = R_camera_marker Rz(+90 deg)``, ``t_camera_pad = t - R_camera_pad c_tag``.

Distortion
----------
``DetectorConfig.radial_distortion`` = ``(k1, k2)`` of OpenCV's model in normalised
coordinates of ``CameraConfig.intrinsics_matrix()``: ``x_d = x (1 + k1 r^2 + k2 r^4)``
(``distCoeffs = (k1, k2, 0, 0)``).  Everything after ``detect`` (PnP, reprojection error,
pixel centre) works on the undistorted corners, so the block's pixel centre is the pinhole
pixel the analytic sensor would report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from uav_land_env.sensors.camera import CameraConfig
from uav_land_env.sensors.tag_block import (
    MAX_AGE_S,
    N_BUNDLE_TAGS,
    check_bundle_fits_block,
    empty_tag_block,
    make_tag_block,
)
from uav_land_env.sensors.tag_bundle import MARKER_CELLS, TAG_FAMILIES, TagBundleConfig
from uav_land_env.validation import check_int_range, check_range, check_vector

#: Rotation taking pad-frame offsets from a tag centre to OpenCV's IPPE_SQUARE marker frame.
_R_MARKER_PAD = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
#: IPPE_SQUARE's corner layout for a unit square (module docstring), ArUco order.
_IPPE_SQUARE_UNIT = np.array(
    [[-0.5, 0.5, 0.0], [0.5, 0.5, 0.0], [0.5, -0.5, 0.0], [-0.5, -0.5, 0.0]]
)
# Reprojection errors below this are corner-noise level; ratios between them mean nothing.
_REPROJECTION_FLOOR_PX = 0.05
_WORLD_UP = np.array([0.0, 0.0, 1.0])
# Edge refinement (``refine_corners_by_edges``): samples along each edge (its middle 60 %,
# away from the corners), samples across it, the search half-width in marker cells and its
# clamp in pixels, and the smallest black-to-white step (grey levels) worth fitting.
_EDGE_SAMPLES = 12
_EDGE_SAMPLE_SPAN = (0.2, 0.8)
_PROFILE_SAMPLES = 17
_SEARCH_HALF_WIDTH_CELLS = 0.9
_SEARCH_HALF_WIDTH_PX = (1.5, 4.0)
_MIN_EDGE_STEP = 10.0
_MIN_EDGE_POINTS = 4
_UNDISTORT_ITERATIONS = 20


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def refine_corners_by_edges(
    grey: np.ndarray, corners_px: np.ndarray, cells_across: int = MARKER_CELLS
) -> np.ndarray:
    """Corners ``(n, 4, 2)`` re-fitted as intersections of the marker's four edge lines.

    Along the middle of each edge, an intensity profile is sampled across it (bilinear,
    up to 0.9 marker cell either side: inside that the marker's black border meets the
    printed white margin and nothing else).  The edge point on a profile is the centroid of
    its black-to-white gradient (the sign rejects the data bits' and the pad border's
    edges); a line fitted through those points is unbiased for any symmetric blur, unlike a
    corner detector on a convex corner.  A tag keeps its input corners when an edge has too
    few usable profiles or a corner would move further than the search half-width.

    Args:
        grey: The uint8 image the corners were detected in.
        corners_px: Corners of each marker, in order around it (ArUco order).
        cells_across: Cells across a marker's black square (8 for tag36h11).
    """
    corners = np.asarray(corners_px, dtype=float)
    n = corners.shape[0]
    if n == 0:
        return corners.copy()
    edge = np.roll(corners, -1, axis=1) - corners  # (n, 4, 2), corner e to e + 1
    length = np.linalg.norm(edge, axis=2, keepdims=True)
    direction = edge / np.maximum(length, 1e-9)
    normal = np.stack([direction[..., 1], -direction[..., 0]], axis=-1)
    outward = np.sum(normal * (corners + edge / 2 - corners.mean(axis=1, keepdims=True)), axis=2)
    normal[outward < 0] *= -1.0
    half_width = np.clip(
        _SEARCH_HALF_WIDTH_CELLS * length.mean(axis=(1, 2)) / cells_across,
        *_SEARCH_HALF_WIDTH_PX,
    )  # (n,)
    along = np.linspace(*_EDGE_SAMPLE_SPAN, _EDGE_SAMPLES)
    across = np.linspace(-1.0, 1.0, _PROFILE_SAMPLES)
    on_edge = corners[:, :, None, :] + along[:, None] * edge[:, :, None, :]  # (n, 4, M, 2)
    offsets = half_width[:, None, None, None] * across  # (n, 1, 1, K)
    samples = on_edge[:, :, :, None, :] + offsets[..., None] * normal[:, :, None, None, :]
    profiles = cv2.remap(
        grey,
        samples[..., 0].reshape(-1, _PROFILE_SAMPLES).astype(np.float32),
        samples[..., 1].reshape(-1, _PROFILE_SAMPLES).astype(np.float32),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    ).astype(float)
    # Outward, black border to white margin is a rise.  No noise threshold on it: any
    # offset subtracted from a sampled ramp biases the centroid by the edge's pixel phase.
    rise = np.clip(np.diff(profiles, axis=1), 0.0, None)
    weight = rise.sum(axis=1)
    mid_offsets = (across[:-1] + across[1:]) / 2.0
    shift = (rise @ mid_offsets) / np.maximum(weight, 1e-12)
    usable = (weight >= _MIN_EDGE_STEP).reshape(n, 4, _EDGE_SAMPLES)
    points = (
        on_edge
        + (shift.reshape(n, 4, _EDGE_SAMPLES) * half_width[:, None, None])[..., None]
        * normal[:, :, None, :]
    )

    # Least-squares line through each edge's usable points: centroid and principal axis.
    w = usable.astype(float)
    count = w.sum(axis=2)
    centroid = np.sum(w[..., None] * points, axis=2) / np.maximum(count, 1.0)[..., None]
    d = (points - centroid[:, :, None, :]) * w[..., None]
    sxx = np.sum(d[..., 0] ** 2, axis=2)
    syy = np.sum(d[..., 1] ** 2, axis=2)
    sxy = np.sum(d[..., 0] * d[..., 1], axis=2)
    angle = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    line_direction = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    # Corner e is where edge e - 1 (arriving) meets edge e (leaving).
    c1, d1 = np.roll(centroid, 1, axis=1), np.roll(line_direction, 1, axis=1)
    denominator = _cross(d1, line_direction)
    safe = np.where(np.abs(denominator) > 1e-6, denominator, 1.0)
    a = _cross(centroid - c1, line_direction) / safe
    refined = c1 + a[..., None] * d1
    moved = np.linalg.norm(refined - corners, axis=2)
    good = (
        np.all(count >= _MIN_EDGE_POINTS, axis=1)
        & np.all(np.abs(denominator) > 1e-6, axis=1)
        & np.all(moved <= half_width[:, None], axis=1)
        & np.all(np.isfinite(refined), axis=(1, 2))
    )
    return np.where(good[:, None, None], refined, corners)


@dataclass(frozen=True)
class DetectorConfig:
    """Detection and pose-fit parameters of the rendered-image tag detector.

    Defaults are tuned on synthetic 640x480 views of the default pad (100 deg FOV): id 23
    (0.40 m, about 14 px) is found from 8 m, a 10 px tag about 2 times in 3 and a 12 px
    one almost always.  Detection plus PnP takes 1-2 ms per frame on one CPU core.

    Attributes:
        min_marker_edge_px: Smallest marker edge (black square) considered, pixels; sets
            OpenCV's ``minMarkerPerimeterRate`` as ``4 edge / max(width, height)``.
        subpixel_refinement: Refine corners with ``CORNER_REFINE_SUBPIX`` (else none).
        edge_refinement: Then re-fit each marker edge as a line through its black-to-white
            gradient and intersect the lines (``refine_corners_by_edges``): it removes the
            0.2 px inward bias that SUBPIX leaves on a square's outer corners.
        corner_refinement_window_px: Half-size of the sub-pixel window; OpenCV shrinks it
            further to 0.3 of a marker cell on small markers.
        adaptive_threshold_window_min_px: Smallest adaptive-threshold window (>= 3).
        adaptive_threshold_window_max_px: Largest adaptive-threshold window.
        adaptive_threshold_window_step_px: Step between windows; each window costs one
            thresholding pass.
        adaptive_threshold_constant: Offset subtracted from the local mean, grey levels.
        pixels_per_cell: Resolution at which marker bits are sampled after removing
            perspective (OpenCV's ``perspectiveRemovePixelPerCell``); 8 (OpenCV: 4) keeps
            1.5-px cells decodable.
        error_correction_rate: Fraction of tag36h11's correctable bits that may be flipped
            (0 to 1; OpenCV's default 0.6).  Higher finds smaller tags, at a higher risk
            of false ids.
        pose_min_edge_px: Tags whose shortest apparent edge is below this are left out of
            the PnP when a larger tag is detected (their corners are decoded from 1.2-px
            cells, and at 0.5 px error they would bend a pose that the large tag fixes);
            they still count as seen and in the pixel centre.  0 uses every tag.
        max_reprojection_error_px: PnP fits with a larger RMS corner error are rejected.
        ambiguity_ratio: When the runner-up pose's error is within this factor of the
            best one, the pose is ambiguous and the expected pad normal decides (>= 1;
            1 disables the tie-break).
        radial_distortion: ``(k1, k2)`` of the renderer's radial distortion, or None for a
            pinhole image (module docstring).
        corner_offset_px: Subtracted from every detected corner, (u, v) pixels: a renderer's
            systematic offset (PyBullet's ER_TINY_RENDERER draws about (+0.5, -0.5) off
            with a field-of-view projection matrix; ``renderer.PyBulletCameraRenderer``
            already compensates it, so leave this at zero there).
    """

    min_marker_edge_px: float = 6.0
    subpixel_refinement: bool = True
    edge_refinement: bool = True
    corner_refinement_window_px: int = 5
    adaptive_threshold_window_min_px: int = 3
    adaptive_threshold_window_max_px: int = 23
    adaptive_threshold_window_step_px: int = 10
    adaptive_threshold_constant: float = 7.0
    pixels_per_cell: int = 8
    error_correction_rate: float = 0.8
    pose_min_edge_px: float = 12.0
    max_reprojection_error_px: float = 2.0
    ambiguity_ratio: float = 2.0
    radial_distortion: tuple[float, float] | None = None
    corner_offset_px: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        check_range("min_marker_edge_px", self.min_marker_edge_px, 2.0, 1000.0)
        for name in ("subpixel_refinement", "edge_refinement"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{name} must be True or False, got {getattr(self, name)!r}")
        check_int_range("corner_refinement_window_px", self.corner_refinement_window_px, 1, 50)
        check_int_range(
            "adaptive_threshold_window_min_px", self.adaptive_threshold_window_min_px, 3, 255
        )
        check_int_range(
            "adaptive_threshold_window_max_px",
            self.adaptive_threshold_window_max_px,
            self.adaptive_threshold_window_min_px,
            255,
        )
        check_int_range(
            "adaptive_threshold_window_step_px", self.adaptive_threshold_window_step_px, 1, 255
        )
        check_range("adaptive_threshold_constant", self.adaptive_threshold_constant, -255.0, 255.0)
        check_int_range("pixels_per_cell", self.pixels_per_cell, 1, 32)
        check_range("error_correction_rate", self.error_correction_rate, 0.0, 1.0)
        check_range("pose_min_edge_px", self.pose_min_edge_px, 0.0, 1000.0)
        check_range(
            "max_reprojection_error_px",
            self.max_reprojection_error_px,
            0.0,
            100.0,
            low_inclusive=False,
        )
        check_range("ambiguity_ratio", self.ambiguity_ratio, 1.0, 1000.0)
        if self.radial_distortion is not None:
            k1k2 = check_vector("radial_distortion", self.radial_distortion, 2, -10.0, 10.0)
            object.__setattr__(self, "radial_distortion", k1k2)
        offset = check_vector("corner_offset_px", self.corner_offset_px, 2, -10.0, 10.0)
        object.__setattr__(self, "corner_offset_px", offset)

    def aruco_parameters(self, camera: CameraConfig) -> cv2.aruco.DetectorParameters:
        """OpenCV detector parameters for images of ``camera``'s size."""
        params = cv2.aruco.DetectorParameters()
        params.minMarkerPerimeterRate = (
            4.0 * self.min_marker_edge_px / max(camera.width_px, camera.height_px)
        )
        params.cornerRefinementMethod = (
            cv2.aruco.CORNER_REFINE_SUBPIX
            if self.subpixel_refinement
            else cv2.aruco.CORNER_REFINE_NONE
        )
        params.cornerRefinementWinSize = self.corner_refinement_window_px
        params.adaptiveThreshWinSizeMin = self.adaptive_threshold_window_min_px
        params.adaptiveThreshWinSizeMax = self.adaptive_threshold_window_max_px
        params.adaptiveThreshWinSizeStep = self.adaptive_threshold_window_step_px
        params.adaptiveThreshConstant = self.adaptive_threshold_constant
        params.perspectiveRemovePixelPerCell = self.pixels_per_cell
        params.errorCorrectionRate = self.error_correction_rate
        return params


@dataclass(frozen=True)
class Detection:
    """The bundle tags found in one image.

    Attributes:
        tag_ids: Detected bundle ids, in the bundle's id order (``bundle.tag_ids``).
        bundle_indices: Index of each detected tag in ``bundle.tag_ids``, int array (n,).
        corners_px: Image corners (n, 4, 2), ArUco order, after ``corner_offset_px``.
        ideal_corners_px: The same corners undistorted to pinhole pixels (a copy of
            ``corners_px`` when no distortion is configured).
    """

    tag_ids: tuple[int, ...]
    bundle_indices: np.ndarray
    corners_px: np.ndarray
    ideal_corners_px: np.ndarray

    @property
    def n_tags(self) -> int:
        """Number of bundle tags detected."""
        return len(self.tag_ids)


@dataclass(frozen=True)
class PoseEstimate:
    """Pose of the pad (bundle) frame in the OpenCV camera frame.

    Attributes:
        R_camera_pad: Rotation (3, 3) mapping pad-frame vectors to the camera frame.
        t_camera_pad_m: Bundle origin in the camera frame (3,), metres.
        reprojection_error_px: RMS distance between the detected (ideal) corners and the
            corners reprojected from this pose, pixels.
    """

    R_camera_pad: np.ndarray
    t_camera_pad_m: np.ndarray
    reprojection_error_px: float


def _empty_detection() -> Detection:
    return Detection((), np.zeros(0, dtype=int), np.zeros((0, 4, 2)), np.zeros((0, 4, 2)))


class BundleDetector:
    """Tag bundle detections from camera images; produces the tag observation block.

    Args:
        camera: Camera intrinsics and mounting (the image size is checked on every frame).
        bundle: Tag layout; must hold ``N_BUNDLE_TAGS`` (3) tags to fit the block.
        config: Detection and pose-fit parameters.

    Call ``reset()`` at the start of an episode, then ``measure(...)`` once per frame.
    ``detect`` and ``estimate_pose`` are the two halves of ``measure`` for diagnostics.
    """

    def __init__(
        self,
        camera: CameraConfig | None = None,
        bundle: TagBundleConfig | None = None,
        config: DetectorConfig | None = None,
    ) -> None:
        self.camera = camera or CameraConfig()
        self.bundle = bundle or TagBundleConfig()
        self.config = config or DetectorConfig()
        check_bundle_fits_block(self.bundle.tag_ids)
        dictionary = cv2.aruco.getPredefinedDictionary(
            getattr(cv2.aruco, TAG_FAMILIES[self.bundle.family][0])
        )
        self._aruco = cv2.aruco.ArucoDetector(dictionary, self.config.aruco_parameters(self.camera))
        self._index_of_id = {tag_id: k for k, tag_id in enumerate(self.bundle.tag_ids)}
        self._K = self.camera.intrinsics_matrix()
        self._distortion = self.config.radial_distortion
        self._corner_offset_px = np.array(self.config.corner_offset_px)
        self._corners_pad_m = self.bundle.tag_corners_pad_m()
        self._centers_pad_m = self.bundle.tag_centers_pad_m()
        self._ippe_squares = [
            np.ascontiguousarray(size * _IPPE_SQUARE_UNIT) for size in self.bundle.tag_sizes_m
        ]
        self._mount_body_m = np.array(self.camera.mount_position_body_m)
        self._image_shape = (self.camera.height_px, self.camera.width_px)
        self._last_detection_s: float | None = None

    @property
    def last_detection_time_s(self) -> float | None:
        """Time of the last accepted detection since ``reset()``, or None."""
        return self._last_detection_s

    def reset(self) -> None:
        """Forget the last detection (the age restarts at ``MAX_AGE_S``)."""
        self._last_detection_s = None

    # -- detection -------------------------------------------------------------------------

    def _grey(self, image: np.ndarray) -> np.ndarray:
        image = np.asarray(image)
        if image.dtype != np.uint8:
            raise TypeError(
                f"image must be uint8, got {image.dtype}; convert with "
                "np.clip(image, 0, 255).astype(np.uint8)"
            )
        if image.ndim == 3 and image.shape[2] == 1:
            image = image[:, :, 0]
        if image.shape[:2] != self._image_shape or image.ndim not in (2, 3):
            raise ValueError(
                f"image must be {self._image_shape[0]}x{self._image_shape[1]} (the camera's "
                f"height x width), grey or RGB(A), got shape {image.shape}"
            )
        if image.ndim == 3:
            if image.shape[2] == 3:
                return cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
            if image.shape[2] == 4:
                return cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGBA2GRAY)
            raise ValueError(f"image must have 1, 3 or 4 channels, got {image.shape[2]}")
        return np.ascontiguousarray(image)

    def detect(self, image: np.ndarray) -> Detection:
        """Find the bundle's tags in a ``uint8`` image (H, W), (H, W, 3) RGB or (H, W, 4) RGBA.

        Raises:
            TypeError, ValueError: only for a wrong dtype or shape; image content never
                raises (an OpenCV failure counts as nothing detected).
        """
        grey = self._grey(image)
        try:
            corners, ids, _ = self._aruco.detectMarkers(grey)
        except cv2.error:
            return _empty_detection()
        if ids is None or len(ids) == 0:
            return _empty_detection()
        found: dict[int, list[np.ndarray]] = {}
        for tag_id, tag_corners in zip(ids.ravel().tolist(), corners, strict=True):
            if tag_id in self._index_of_id:
                found.setdefault(tag_id, []).append(tag_corners.reshape(4, 2))
        unique = sorted(
            (
                (self._index_of_id[tag_id], copies[0])
                for tag_id, copies in found.items()
                if len(copies) == 1
            ),
            key=lambda item: item[0],
        )
        if not unique:
            return _empty_detection()
        indices = np.array([index for index, _ in unique], dtype=int)
        corners_px = np.array([c for _, c in unique], dtype=float)
        if self.config.edge_refinement:
            corners_px = refine_corners_by_edges(grey, corners_px)
        corners_px -= self._corner_offset_px
        ideal = corners_px.copy() if self._distortion is None else self._undistort(corners_px)
        valid = np.all(np.isfinite(ideal), axis=(1, 2))
        if not np.any(valid):
            return _empty_detection()
        indices, corners_px, ideal = indices[valid], corners_px[valid], ideal[valid]
        return Detection(
            tuple(self.bundle.tag_ids[k] for k in indices.tolist()), indices, corners_px, ideal
        )

    def _undistort(self, corners_px: np.ndarray) -> np.ndarray:
        """Ideal pixels of distorted ones: Newton's method on the radius (NaN past the fold).

        ``cv2.undistortPoints`` runs 5 fixed-point steps by default, which leaves pixels of
        error in the image corners for ``|k1|`` around 0.1.
        """
        k1, k2 = self.config.radial_distortion
        centre = np.array([self.camera.cx_px, self.camera.cy_px])
        focal = np.array([self.camera.fx_px, self.camera.fy_px])
        xy = (corners_px - centre) / focal
        r_distorted = np.hypot(xy[..., 0], xy[..., 1])
        r = r_distorted.copy()
        for _ in range(_UNDISTORT_ITERATIONS):
            r2 = r * r
            residual = r * (1.0 + k1 * r2 + k2 * r2 * r2) - r_distorted
            slope = 1.0 + 3.0 * k1 * r2 + 5.0 * k2 * r2 * r2
            # Past the fold of the lens curve (slope <= 0) no ideal point maps here.
            r = np.where(slope > 0.0, r - residual / np.maximum(slope, 1e-12), np.nan)
        scale = r / np.maximum(r_distorted, 1e-12)
        return xy * scale[..., None] * focal + centre

    # -- pose ------------------------------------------------------------------------------

    def _rms_error(
        self, rvec: np.ndarray, tvec: np.ndarray, object_m: np.ndarray, image_px: np.ndarray
    ) -> float:
        projected, _ = cv2.projectPoints(object_m, rvec, tvec, self._K, None)
        return float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - image_px) ** 2, axis=1))))

    def _candidates(
        self, bundle_indices: np.ndarray, ideal_corners_px: np.ndarray
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """(rvec, tvec) of the pad from IPPE_SQUARE on the largest of the given tags."""
        # Shoelace area of each quadrilateral: the largest tag is the best-conditioned seed.
        u, v = ideal_corners_px[:, :, 0], ideal_corners_px[:, :, 1]
        areas = np.abs(np.sum(u * np.roll(v, -1, axis=1) - np.roll(u, -1, axis=1) * v, axis=1))
        seed = int(np.argmax(areas))
        index = int(bundle_indices[seed])
        _, rvecs, tvecs, _ = cv2.solvePnPGeneric(
            self._ippe_squares[index],
            np.ascontiguousarray(ideal_corners_px[seed]),
            self._K,
            None,
            flags=cv2.SOLVEPNP_IPPE_SQUARE,
        )
        candidates = []
        center = self._centers_pad_m[index]
        for rvec, tvec in zip(rvecs, tvecs, strict=True):
            R_camera_marker, _ = cv2.Rodrigues(rvec)
            R_camera_pad = R_camera_marker @ _R_MARKER_PAD
            t_camera_pad = tvec.ravel() - R_camera_pad @ center
            candidates.append((cv2.Rodrigues(R_camera_pad)[0], t_camera_pad.reshape(3, 1)))
        return candidates

    def _pose_tags(self, ideal_corners_px: np.ndarray) -> np.ndarray:
        """Mask of the detected tags that enter the PnP (see ``pose_min_edge_px``)."""
        sides = np.linalg.norm(ideal_corners_px - np.roll(ideal_corners_px, -1, axis=1), axis=2)
        large = sides.min(axis=1) >= self.config.pose_min_edge_px
        return large if np.any(large) else np.ones(len(large), dtype=bool)

    def estimate_pose(
        self, detection: Detection, expected_pad_normal_camera: np.ndarray | None = None
    ) -> PoseEstimate | None:
        """Camera-frame pose of the bundle from one PnP over the detected tags' corners.

        Every detected tag enters the fit except those below ``pose_min_edge_px`` while a
        larger one is in view.

        Args:
            detection: The output of ``detect``.
            expected_pad_normal_camera: Unit pad normal expected in the camera frame (e.g.
                world up through the estimated attitude); breaks the flip ambiguity
                between near-equal fits.  None: the lowest error always wins.

        Returns:
            The pose, or None when nothing was detected, no solution has the pad in front
            of and facing the camera, or the best fit's RMS error exceeds
            ``max_reprojection_error_px``.
        """
        if detection.n_tags == 0:
            return None
        used = self._pose_tags(detection.ideal_corners_px)
        bundle_indices = detection.bundle_indices[used]
        ideal_corners_px = detection.ideal_corners_px[used]
        object_m = np.ascontiguousarray(self._corners_pad_m[bundle_indices].reshape(-1, 3))
        image_px = np.ascontiguousarray(ideal_corners_px.reshape(-1, 2))
        try:
            candidates = self._candidates(bundle_indices, ideal_corners_px)
            if len(bundle_indices) >= 2:
                refined = []
                for rvec, tvec in candidates:
                    n_solutions, rvecs, tvecs, _ = cv2.solvePnPGeneric(
                        object_m,
                        image_px,
                        self._K,
                        None,
                        useExtrinsicGuess=True,
                        flags=cv2.SOLVEPNP_ITERATIVE,
                        rvec=rvec.copy(),
                        tvec=tvec.copy(),
                    )
                    if n_solutions:
                        refined.append((rvecs[0], tvecs[0]))
                candidates = refined
            scored = []
            for rvec, tvec in candidates:
                if not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
                    continue
                R_camera_pad, _ = cv2.Rodrigues(rvec)
                t = tvec.ravel()
                # In front of the camera, and the pad's top (+z) turned towards it.
                if t[2] <= self.camera.near_clip_m or float(R_camera_pad[:, 2] @ t) >= 0.0:
                    continue
                error = self._rms_error(rvec, tvec, object_m, image_px)
                if math.isfinite(error):
                    scored.append((error, R_camera_pad, t))
        except cv2.error:
            return None
        if not scored:
            return None
        scored.sort(key=lambda item: item[0])
        best = scored[0]
        if expected_pad_normal_camera is not None and len(scored) > 1:
            runner_up = scored[1]
            floor = max(best[0], _REPROJECTION_FLOOR_PX)
            if runner_up[0] <= self.config.ambiguity_ratio * floor:
                normal = np.asarray(expected_pad_normal_camera, dtype=float)
                best = max(best, runner_up, key=lambda item: float(item[1][:, 2] @ normal))
        error, R_camera_pad, t_camera_pad = best
        if error > self.config.max_reprojection_error_px:
            return None
        return PoseEstimate(R_camera_pad, t_camera_pad.copy(), error)

    # -- the observation block -------------------------------------------------------------

    def measure(
        self,
        time_s: float,
        image: np.ndarray,
        drone_position_world_m: np.ndarray,
        R_world_body_estimated: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """One camera frame: the tag observation block (see ``tag_block``).

        Args:
            time_s: Simulation time of the frame, for ``tag_age_s``.
            image: The camera frame, ``uint8`` grey, RGB or RGBA of the camera's size.
            drone_position_world_m: Body position, ENU (3,).  The block is relative, so it
                is not used; it keeps the signature of the analytic sensor's chain.
            R_world_body_estimated: Autopilot's attitude estimate (3, 3); rotates the
                camera-frame pose to the world, as onboard.

        Returns the "not visible" block (zeros, and the age) when no bundle tag is found or
        the pose fit is rejected; never raises on image content.
        """
        del drone_position_world_m  # relative block; see the docstring
        R_world_body = np.asarray(R_world_body_estimated, dtype=float)
        R_world_camera = R_world_body @ self.camera.R_body_camera
        detection = self.detect(image)
        pose = None
        if detection.n_tags:
            pose = self.estimate_pose(detection, R_world_camera.T @ _WORLD_UP)
        if pose is None:
            last = self._last_detection_s
            return empty_tag_block(MAX_AGE_S if last is None else time_s - last)
        self._last_detection_s = time_s

        relative_position = R_world_camera @ pose.t_camera_pad_m + R_world_body @ self._mount_body_m
        pad_x_world = R_world_camera @ pose.R_camera_pad[:, 0]
        ids_seen = [False] * N_BUNDLE_TAGS
        for index in detection.bundle_indices.tolist():
            ids_seen[index] = True
        return make_tag_block(
            ids_seen,
            relative_position,
            math.atan2(pad_x_world[1], pad_x_world[0]),
            detection.ideal_corners_px.reshape(-1, 2).mean(axis=0),
            pose.reprojection_error_px,
        )
