"""The AprilTag bundle printed on the rover's landing pad, and its render assets.

Pad frame
---------
Origin at the landing point, which is the bundle origin, on the pad's top surface; x
forward along the rover, y left, z up.  The pad is a ``pad_size_m = (length_x, width_y)``
rectangle centred on that origin.  The default layout puts the centre of id 19 on the
origin, so the smallest tag marks the touchdown point.

Tag orientation
---------------
Each tag is printed so that its marker image (as OpenCV's ``generateImageMarker`` draws
it) has image-up along pad +x and image-right along pad -y; seen from above (from +z) it
reads un-mirrored.  A camera whose image-up points along pad +x (the drone aligned with
the rover) therefore sees every marker upright, and OpenCV's ArUco corner order
(top-left, top-right, bottom-right, bottom-left of the marker image) is, in the pad frame::

    top-left = (+s/2, +s/2)   top-right = (+s/2, -s/2)
    bottom-left = (-s/2, +s/2)   bottom-right = (-s/2, -s/2)   (plus the tag centre)

``tag_corners_pad_m()`` returns the corners in that order, so a rendered detector's
corners and these object points can go straight into ``cv2.solvePnP``.

Sizes
-----
``tag_sizes_m`` is the edge of the black square (which includes the marker's one-cell
black border).  tag36h11 is 8 cells across that square (6 data + 2 border); the printed
tag adds one white cell on each side, so it is 10/8 = 1.25 times the size.

Assets
------
``write_pad_assets(directory)`` writes ``pad_texture.png`` (grayscale, image-up = pad +x,
image-right = pad -y, exactly the pad's extent) and ``pad.obj`` / ``pad.mtl``, one quad of
``pad_size_m`` at z = 0 in the pad frame whose UVs put that texture the right way round.
The committed copies live in ``DEFAULT_ASSET_DIR``.  In PyBullet::

    visual = p.createVisualShape(p.GEOM_MESH, fileName=str(asset_dir / "pad.obj"))
    body = p.createMultiBody(baseVisualShapeIndex=visual, ...)
    texture = p.loadTexture(str(asset_dir / "pad_texture.png"))
    p.changeVisualShape(body, -1, textureUniqueId=texture)
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uav_land_env.pad_geometry import (
    DEFAULT_ASSET_DIR,
    PAD_MTL_FILE,
    PAD_OBJ_FILE,
    PAD_TEXTURE_FILE,
    PAD_TEXTURE_PX_PER_M,
)
from uav_land_env.validation import check_choice, check_int_range, check_positive, check_vector

#: Families supported, mapped to the OpenCV dictionary name and their number of ids.
TAG_FAMILIES: dict[str, tuple[str, int]] = {"tag36h11": ("DICT_APRILTAG_36h11", 587)}
#: Cells across the black square of a tag36h11 marker (6 data + 2 black border).
MARKER_CELLS = 8
#: Printed tag edge over black-square edge: one white cell of margin on each side.
PRINTED_SCALE = (MARKER_CELLS + 2) / MARKER_CELLS

# Corner offsets in units of the black-square edge, in ArUco order (see module docstring).
_CORNER_OFFSETS = np.array([[0.5, 0.5], [0.5, -0.5], [-0.5, -0.5], [-0.5, 0.5]])
_GEOMETRY_TOLERANCE_M = 1e-9


def _as_tuple_of_pairs(name: str, value: object) -> tuple[tuple[float, float], ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise TypeError(f"{name} must be a list of (x, y) pairs, got {value!r}")
    return tuple(check_vector(f"{name}[{i}]", pair, 2) for i, pair in enumerate(value))


@dataclass(frozen=True)
class TagBundleConfig:
    """Layout of the multi-scale AprilTag bundle on the landing pad.

    Defaults: the reference "landing_pad" bundle, ids 23 (0.40 m), 11 (0.15 m) and 19
    (0.05 m), placed along the pad's x axis so that no two printed tags overlap (the
    reference README's offsets made them overlap).

    Attributes:
        family: AprilTag family; only ``"tag36h11"``.
        tag_ids: Marker ids, in the order every per-tag array of this package uses.
        tag_sizes_m: Black-square edge of each tag, metres.
        tag_positions_pad_m: (x, y) of each tag centre in the pad frame, metres.
        pad_size_m: (length along pad x, width along pad y) of the pad, centred on the
            origin, metres.

    Raises:
        ValueError: when a printed tag (black square plus its white margin) leaves the pad
            or overlaps another printed tag; the message names the ids.
    """

    family: str = "tag36h11"
    tag_ids: tuple[int, ...] = (23, 11, 19)
    tag_sizes_m: tuple[float, ...] = (0.40, 0.15, 0.05)
    tag_positions_pad_m: tuple[tuple[float, float], ...] = ((0.30, 0.0), (-0.20, 0.0), (0.0, 0.0))
    pad_size_m: tuple[float, float] = (1.1, 0.6)

    def __post_init__(self) -> None:
        check_choice("family", self.family, TAG_FAMILIES)
        n_ids = TAG_FAMILIES[self.family][1]
        if isinstance(self.tag_ids, (str, bytes)) or not isinstance(self.tag_ids, (list, tuple)):
            raise TypeError(f"tag_ids must be a list of integers, got {self.tag_ids!r}")
        ids = tuple(
            check_int_range(f"tag_ids[{i}]", v, 0, n_ids - 1) for i, v in enumerate(self.tag_ids)
        )
        if not ids:
            raise ValueError("tag_ids must name at least one tag")
        if len(set(ids)) != len(ids):
            raise ValueError(f"tag_ids must be unique, got {list(ids)}")
        sizes = check_vector("tag_sizes_m", self.tag_sizes_m, len(ids))
        for i, size in enumerate(sizes):
            check_positive(f"tag_sizes_m[{i}]", size)
        positions = _as_tuple_of_pairs("tag_positions_pad_m", self.tag_positions_pad_m)
        if len(positions) != len(ids):
            raise ValueError(
                f"tag_positions_pad_m must have one (x, y) per tag id ({len(ids)}), "
                f"got {len(positions)}"
            )
        pad = check_vector("pad_size_m", self.pad_size_m, 2)
        for i, extent in enumerate(pad):
            check_positive(f"pad_size_m[{i}]", extent)
        object.__setattr__(self, "tag_ids", ids)
        object.__setattr__(self, "tag_sizes_m", sizes)
        object.__setattr__(self, "tag_positions_pad_m", positions)
        object.__setattr__(self, "pad_size_m", pad)
        self._check_layout()

    def _check_layout(self) -> None:
        half_pad = np.array(self.pad_size_m) / 2.0
        printed = self.printed_sizes_m
        for tag_id, (x, y), side in zip(
            self.tag_ids, self.tag_positions_pad_m, printed, strict=True
        ):
            reach = np.abs([x, y]) + side / 2.0
            if np.any(reach > half_pad + _GEOMETRY_TOLERANCE_M):
                raise ValueError(
                    f"tag {tag_id} at ({x:g}, {y:g}) m, printed {side:g} m wide, leaves the "
                    f"{self.pad_size_m[0]:g} x {self.pad_size_m[1]:g} m pad; move it inward "
                    "or enlarge pad_size_m"
                )
        for i, j in itertools.combinations(range(len(self.tag_ids)), 2):
            gap = np.abs(np.subtract(self.tag_positions_pad_m[i], self.tag_positions_pad_m[j]))
            half_sum = (printed[i] + printed[j]) / 2.0
            if np.all(gap < half_sum - _GEOMETRY_TOLERANCE_M):
                raise ValueError(
                    f"printed tags {self.tag_ids[i]} and {self.tag_ids[j]} overlap (each "
                    f"printed tag is {PRINTED_SCALE:g}x its black square); move them at "
                    f"least {half_sum:g} m apart along x or y"
                )

    @property
    def n_tags(self) -> int:
        """Number of tags in the bundle."""
        return len(self.tag_ids)

    @property
    def printed_sizes_m(self) -> np.ndarray:
        """Edge of each printed tag (black square plus white margin), metres."""
        return np.array(self.tag_sizes_m) * PRINTED_SCALE

    def tag_index(self, tag_id: int) -> int:
        """Position of ``tag_id`` in ``tag_ids``."""
        try:
            return self.tag_ids.index(tag_id)
        except ValueError:
            raise ValueError(f"tag id {tag_id} is not in the bundle {list(self.tag_ids)}") from None

    def tag_centers_pad_m(self) -> np.ndarray:
        """Tag centres in the pad frame, shape ``(n_tags, 3)`` with z = 0."""
        centers = np.zeros((self.n_tags, 3))
        centers[:, :2] = self.tag_positions_pad_m
        return centers

    def tag_corners_pad_m(self) -> np.ndarray:
        """Black-square corners in the pad frame, shape ``(n_tags, 4, 3)``, z = 0.

        Corner order per tag is OpenCV's ArUco order (top-left, top-right, bottom-right,
        bottom-left of the marker image), with marker-up along pad +x and marker-right
        along pad -y.
        """
        corners = np.zeros((self.n_tags, 4, 3))
        sizes = np.array(self.tag_sizes_m)[:, None, None]
        corners[:, :, :2] = np.array(self.tag_positions_pad_m)[:, None, :] + sizes * _CORNER_OFFSETS
        return corners

    def marker_image(self, tag_id: int, side_px: int) -> np.ndarray:
        """The black square of ``tag_id`` (no white margin) as a ``side_px`` uint8 image."""
        import cv2

        self.tag_index(tag_id)
        dictionary = cv2.aruco.getPredefinedDictionary(
            getattr(cv2.aruco, TAG_FAMILIES[self.family][0])
        )
        return cv2.aruco.generateImageMarker(dictionary, tag_id, side_px)

    def make_pad_texture(self, px_per_m: float = PAD_TEXTURE_PX_PER_M) -> np.ndarray:
        """Grayscale uint8 image of the pad: real tag36h11 markers on white.

        Shape ``(rows, cols) = (round(length_x * px_per_m), round(width_y * px_per_m))``;
        image-up is pad +x and image-right is pad -y, so the texture reads like the pad
        seen from above with the rover's front at the top.  Tag edges are rounded to whole
        texels (at most half a texel, 0.4 mm at the default resolution).
        """
        check_positive("px_per_m", px_per_m)
        rows = round(self.pad_size_m[0] * px_per_m)
        cols = round(self.pad_size_m[1] * px_per_m)
        texture = np.full((rows, cols), 255, dtype=np.uint8)
        for tag_id, (x, y), size in zip(
            self.tag_ids, self.tag_positions_pad_m, self.tag_sizes_m, strict=True
        ):
            side = round(size * px_per_m)
            if side < MARKER_CELLS:
                raise ValueError(
                    f"px_per_m={px_per_m:g} draws tag {tag_id} only {side} px wide; "
                    f"use at least {MARKER_CELLS / size:g} px per metre"
                )
            top = round(rows / 2.0 - x * px_per_m - side / 2.0)
            left = round(cols / 2.0 - y * px_per_m - side / 2.0)
            texture[top : top + side, left : left + side] = self.marker_image(tag_id, side)
        return texture

    def pad_obj_text(self, texture_file: str = PAD_TEXTURE_FILE) -> tuple[str, str]:
        """The ``(obj, mtl)`` text of the textured pad quad, in the pad frame at z = 0.

        UVs follow the OBJ convention (v = 0 is the bottom row of the image):
        ``u = 0.5 - y / width_y`` (image-right = pad -y) and ``v = 0.5 + x / length_x``
        (image-up = pad +x).
        """
        half_x, half_y = self.pad_size_m[0] / 2.0, self.pad_size_m[1] / 2.0
        # Counter-clockwise seen from +z, so the face normal is +z.
        vertices = [(half_x, half_y), (-half_x, half_y), (-half_x, -half_y), (half_x, -half_y)]
        lines = [
            "# Landing pad quad, generated by uav_land_env.sensors.tag_bundle.write_pad_assets",
            f"mtllib {PAD_MTL_FILE}",
            "o pad",
        ]
        lines += [f"v {x:.6f} {y:.6f} 0.000000" for x, y in vertices]
        for x, y in vertices:
            u = 0.5 - y / self.pad_size_m[1]
            v = 0.5 + x / self.pad_size_m[0]
            lines.append(f"vt {u:.6f} {v:.6f}")
        lines += [
            "vn 0.000000 0.000000 1.000000",
            "usemtl pad",
            "f 1/1/1 2/2/1 3/3/1",
            "f 1/1/1 3/3/1 4/4/1",
        ]
        mtl = [
            "# Landing pad material, generated by uav_land_env.sensors.tag_bundle.write_pad_assets",
            "newmtl pad",
            "Ka 1.000000 1.000000 1.000000",
            "Kd 1.000000 1.000000 1.000000",
            "Ks 0.000000 0.000000 0.000000",
            "d 1.000000",
            "illum 1",
            f"map_Kd {texture_file}",
        ]
        return "\n".join(lines) + "\n", "\n".join(mtl) + "\n"

    def write_pad_assets(
        self, directory: str | Path, px_per_m: float = PAD_TEXTURE_PX_PER_M
    ) -> dict[str, Path]:
        """Write ``pad_texture.png``, ``pad.obj`` and ``pad.mtl`` into ``directory``.

        Returns the written paths keyed ``"texture"``, ``"obj"`` and ``"mtl"``.  The output
        depends only on this configuration and ``px_per_m``.
        """
        import cv2

        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        paths = {
            "texture": directory / PAD_TEXTURE_FILE,
            "obj": directory / PAD_OBJ_FILE,
            "mtl": directory / PAD_MTL_FILE,
        }
        if not cv2.imwrite(
            str(paths["texture"]), self.make_pad_texture(px_per_m), [cv2.IMWRITE_PNG_COMPRESSION, 9]
        ):
            raise OSError(f"could not write {paths['texture']}")
        obj, mtl = self.pad_obj_text(PAD_TEXTURE_FILE)
        paths["obj"].write_text(obj)
        paths["mtl"].write_text(mtl)
        return paths


def write_pad_assets(
    directory: str | Path = DEFAULT_ASSET_DIR,
    bundle: TagBundleConfig | None = None,
    px_per_m: float = PAD_TEXTURE_PX_PER_M,
) -> dict[str, Path]:
    """Write the pad assets of ``bundle`` (the default layout if None).

    See ``TagBundleConfig.write_pad_assets``.  ``python -m uav_land_env.sensors.tag_bundle``
    regenerates the committed assets.
    """
    return (bundle or TagBundleConfig()).write_pad_assets(directory, px_per_m)


if __name__ == "__main__":
    for kind, path in write_pad_assets().items():
        print(f"{kind}: {path}")
