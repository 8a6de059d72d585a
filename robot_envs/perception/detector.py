"""Cup detectors: from an RGB image to the cup's rotated box (four corners).

Paper: Sec. III-A, Fig. 2 (the network's rotated box). The detectors here are classical OpenCV: they segment
the cup's colour (:class:`DarkCupDetector` for the paper's black cup, :class:`ColourCupDetector` for a
saturated colour; :func:`detector_for_colour` picks one) and fit the box to the region shaped like the cup.
Any object with a ``detect(rgb, offset)`` method returning a :class:`BoxDetection` or :class:`NotFound` (the
:class:`CupDetector` protocol) can replace them, a learned detector included.
"""

from __future__ import annotations

import colorsys
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import cv2
import numpy as np
from numpy.typing import NDArray

from robot_envs.perception.geometry import FloatArray, box_center_angle
from robot_envs.validation import check_field_types


@dataclass(frozen=True)
class NotFound:
    """
    The detector or the pipeline found no cup; no pose is made up.

    :param reason: why, in words (out of view, occluded, no valid depth, ...)
    """

    reason: str

    def __bool__(self) -> bool:
        return False


@dataclass(frozen=True)
class BoxDetection:
    """
    A rotated box around the cup's body, in full-image continuous pixel coordinates.

    :param corners: (4, 2) corners ``(u, v)`` in order around the box
    :param area: the number of pixels of the region the box was fitted to
    :param handle_side: where the cup's handle shows, looking up the box's axis: +1 on its right, -1 on its
        left, 0 not seen (a detector that does not look for it)
    """

    corners: FloatArray
    area: int
    handle_side: int = 0

    @cached_property
    def _center_angle(self) -> tuple[float, float, float]:
        # a perception pass reads the centre and the angle a dozen times: compute them once (the box is frozen)
        return box_center_angle(self.corners)

    @property
    def center(self) -> tuple[float, float]:
        """``(C_x, C_y)`` of Fig. 2: the mean of the four corners."""
        cx, cy, _ = self._center_angle
        return cx, cy

    @property
    def angle_deg(self) -> float:
        """theta of Fig. 2, degrees (see :func:`~robot_envs.perception.geometry.box_center_angle`)."""
        return self._center_angle[2]

    @property
    def axis(self) -> FloatArray:
        """Unit image direction of the box's long side, pointing up the image."""
        t = np.radians(self.angle_deg)
        return np.array([-np.sin(t), -np.cos(t)])

    @property
    def size(self) -> tuple[float, float]:
        """(length of the long side, length of the short side), pixels."""
        a = float(np.linalg.norm(self.corners[1] - self.corners[0]))
        b = float(np.linalg.norm(self.corners[2] - self.corners[1]))
        return max(a, b), min(a, b)


#: a test of a candidate box: None to accept it, or the reason for rejecting it
Acceptor = Callable[[BoxDetection], "str | None"]


class CupDetector(Protocol):
    """What the pose pipeline needs of a detector."""

    def detect(
        self,
        rgb: NDArray[np.uint8],
        offset: tuple[int, int] = (0, 0),
        accept: Acceptor | None = None,
        where: NDArray[np.bool_] | None = None,
    ) -> BoxDetection | NotFound:
        """
        The cup's rotated box in ``rgb``.

        :param rgb: (h, w, 3) uint8 colour image, row 0 at the top
        :param offset: ``(u0, v0)`` of this image in the full frame (a region of interest), added to the corners
        :param accept: a further test of a candidate box (the pipeline checks its size against the depth): returns
            None to accept it, or the reason for rejecting it
        :param where: (h, w) the only pixels that may be the cup's, whatever their colour (the pipeline passes the
            pixels off its depth edges, so that objects of the cup's colour at another depth stay apart); None: all
        """
        ...


def principal_axes(pts: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The mean of (n, 2) points and their principal axes: (centre, major, minor), unit vectors."""
    centre = pts.mean(axis=0)
    _, evecs = np.linalg.eigh(np.cov((pts - centre).T))
    return centre, evecs[:, 1], evecs[:, 0]


def body_sides(along: FloatArray, across: FloatArray, middle: float = 0.8, narrow: float = 10.0) -> tuple[float, float]:
    """
    Where the cup's body's sides are, across its axis: over the one-pixel slices along the axis in the ``middle``
    fraction of its length, the narrowest ones (width within a pixel of the ``narrow`` percentile), the median of
    their two extremes. A bump on one side (the handle seen end-on, over up to about 70 % of the length) moves
    neither; a cylinder's silhouette has straight sides, its ends' arcs lie within them.

    :param along: the region's pixel centres along the axis (pixels, from the region's centre)
    :param across: the same pixels across the axis
    :param middle: the fraction of the length whose slices count
    :param narrow: the percentile of the slices' widths that the body's slices lie within a pixel of
    :return: (low, high), the sides' pixel-centre coordinates across the axis
    """
    mid, half = 0.5 * (along.max() + along.min()), 0.5 * (along.max() - along.min())
    sel = np.abs(along - mid) <= middle * half
    slices = np.floor(along[sel]).astype(np.int64)
    if len(slices) == 0:
        return float(across.min()), float(across.max())
    order = np.argsort(slices, kind="stable")
    slices, values = slices[order], across[sel][order]
    starts = np.flatnonzero(np.r_[True, slices[1:] != slices[:-1]])
    low, high = np.minimum.reduceat(values, starts), np.maximum.reduceat(values, starts)
    width = high - low
    body = width <= np.percentile(width, narrow) + 1.0
    return float(np.median(low[body])), float(np.median(high[body]))


@dataclass(frozen=True)
class RegionCupDetector:
    """
    Segment the pixels of the cup's colour (:meth:`mask`), keep the regions shaped like the cup's body, fit a
    rotated box. Subclasses say which pixels are the cup's.

    The handle (thin, at the body's side) is cut off by a morphological opening whose size follows the
    region's own width, so the box is the body's. The box's axes are the region's principal axes (sub-pixel,
    where ``cv2.minAreaRect`` snaps to the pixel grid); its sides and centre are the region's extents along them.

    :param min_area: smallest body region kept, pixels
    :param opening_ratio: diameter of the opening's disc as a fraction of the region's width
    :param aspect_range: accepted (min, max) ratio of the box's long to short side (the cup's: 2 h / 2 r)
    :param min_fill: smallest accepted fraction of the box covered by the region
    :param max_candidates: regions examined, largest first
    :param min_handle_pixels: pixels beyond the body's sides that show the handle, and so which side of the
        cup faces the camera (fewer: ``handle_side`` 0)
    :param bump_ratio: a body region wider than this many times its sides' widths (:func:`body_sides`), by a bump
        on one side only, carries the handle (seen end-on, the handle is as thick as the opening): the box is fitted
        to the sides. None (default): off; a black gripper next to a black cup is such a bump too, so the rule is for
        images whose robot pixels the self-filter has left out (``CupHandoverScene.cup_detector`` turns it on
        there, at 1.15)
    """

    min_area: int = 60
    opening_ratio: float = 0.6
    aspect_range: tuple[float, float] = (1.3, 2.1)
    min_fill: float = 0.8
    max_candidates: int = 20
    min_handle_pixels: int = 8
    bump_ratio: float | None = None

    #: the pixels' description in the reasons of a NotFound
    what = "cup-coloured"
    #: whether the detector needs the pipeline's ``where`` mask of the pixels in the operator's space (it tells the
    #: cup by its shape and depth, not its colour)
    needs_depth = False

    def __post_init__(self) -> None:
        check_field_types(self)
        if not (0.0 < self.opening_ratio < 1.0):
            raise ValueError(f"opening_ratio must lie in (0, 1), got {self.opening_ratio}")
        if self.bump_ratio is not None and not self.bump_ratio > 1.0:
            raise ValueError(f"bump_ratio must be above 1 or None, got {self.bump_ratio}")
        if not (1.0 <= self.aspect_range[0] < self.aspect_range[1]):
            raise ValueError(f"aspect_range must be (min, max) with 1 <= min < max, got {self.aspect_range}")

    def mask(self, rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """1 where a pixel of ``rgb`` may be the cup's, else 0."""
        raise NotImplementedError

    def detect(
        self,
        rgb: NDArray[np.uint8],
        offset: tuple[int, int] = (0, 0),
        accept: Acceptor | None = None,
        where: NDArray[np.bool_] | None = None,
    ) -> BoxDetection | NotFound:
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be an (h, w, 3) uint8 image, got {rgb.shape} {rgb.dtype}")
        mask = self.mask(rgb)
        if where is not None:
            if where.shape != rgb.shape[:2]:
                raise ValueError(f"where must be an {rgb.shape[:2]} mask like the image, got {where.shape}")
            mask = mask & where.astype(np.uint8)
        _, found, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        labels = np.asarray(found, dtype=np.int32)
        order = [i for i in np.argsort(-stats[1:, cv2.CC_STAT_AREA]) + 1 if stats[i, cv2.CC_STAT_AREA] >= self.min_area]
        if not order:
            return NotFound(f"no {self.what} region large enough in view")
        reasons = []
        for label in order[: self.max_candidates]:
            result = self._fit(labels, stats[label], label, rgb.shape[:2], offset)
            if isinstance(result, BoxDetection):
                rejected = accept(result) if accept is not None else None
                if rejected is None:
                    return result
                result = NotFound(rejected)
            reasons.append(result.reason)
        counts: dict[str, int] = {}
        for r in reasons:
            counts[r.split(" (")[0]] = counts.get(r.split(" (")[0], 0) + 1
        summary = "; ".join(f"{n} x {r}" for r, n in counts.items())
        return NotFound(f"no cup-shaped {self.what} region among {len(reasons)} candidates: {summary}")

    @staticmethod
    def _refine_axis(
        mask: NDArray[np.bool_], origin: tuple[float, float], centre: FloatArray, major: FloatArray, minor: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """
        The axis direction from the two long edges alone: the ends of a cylinder's silhouette bulge unevenly
        (the end faces seen obliquely, a polygonal rendering of the rims), which tilts the principal axes of
        the whole region by up to a degree or two; a least-squares line through the middle of each long edge
        does not see the ends.
        """
        contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not contours:
            return major, minor
        edge = max(contours, key=len).reshape(-1, 2) + np.asarray(origin)
        rel = edge - centre
        along, across = rel @ major, rel @ minor
        middle = np.abs(along) < 0.55 * np.abs(along).max()
        slopes = []
        for side in (across < 0, across > 0):
            sel = middle & side
            if sel.sum() >= 5 and np.ptp(along[sel]) > 0:
                slopes.append(np.polyfit(along[sel], across[sel], 1)[0])
        if not slopes:
            return major, minor
        direction = major + float(np.mean(slopes)) * minor
        direction /= np.linalg.norm(direction)
        return direction, np.array([-direction[1], direction[0]])

    def _without_bump(self, pts: FloatArray, along: FloatArray, across: FloatArray) -> FloatArray | None:
        """
        The body's pixels without the handle, where the handle stays on the body as a bump on one side (seen
        end-on it is about as thick as the opening); None where there is none, or with ``bump_ratio`` None. The
        bump tilts the region's axes: the sides are found, the bump cut off, the axes fitted again, twice.
        """
        ratio = self.bump_ratio
        if ratio is None:
            return None
        found = None
        for _ in range(2):
            low, high = body_sides(along, across)
            below, above = int(np.sum(across < low - 0.5)), int(np.sum(across > high + 0.5))
            # on one side: what sticks out on both is another object merged with the cup, not its handle
            one_sided = min(below, above) <= 0.4 * max(below, above)
            if not (one_sided and across.max() - across.min() + 1.0 > ratio * (high - low + 1.0)):
                break
            found = pts = pts[(across >= low - 0.5) & (across <= high + 0.5)]
            centre, major, minor = principal_axes(pts)
            along, across = (pts - centre) @ major, (pts - centre) @ minor
        return found

    def _fit(
        self, labels: NDArray[np.int32], stat: NDArray[np.int32], label: int, shape: tuple[int, ...], offset: tuple[int, int]
    ) -> BoxDetection | NotFound:
        x, y, w, h = (int(v) for v in stat[:4])
        if x <= 0 or y <= 0 or x + w >= shape[1] or y + h >= shape[0]:
            return NotFound(f"a {self.what} region touches the image border (partly out of view)")
        pad = 2
        x0, y0 = max(0, x - pad), max(0, y - pad)
        x1, y1 = min(shape[1], x + w + pad), min(shape[0], y + h + pad)
        region = (labels[y0:y1, x0:x1] == label).astype(np.uint8)
        half_width = float(cv2.distanceTransform(region, cv2.DIST_L2, 5).max())
        k = max(3, round(2.0 * half_width * self.opening_ratio) | 1)
        body = cv2.morphologyEx(region, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
        n, sub, sub_stats, _ = cv2.connectedComponentsWithStats(body, connectivity=8)
        if n < 2:
            return NotFound("region vanished under the opening (too thin for a cup)")
        keep = int(np.argmax(sub_stats[1:, cv2.CC_STAT_AREA])) + 1
        vs, us = np.nonzero(sub == keep)
        area = len(us)
        if area < self.min_area:
            return NotFound(f"body region of {area} px is below min_area={self.min_area}")
        # continuous coordinates: pixel i spans [i, i + 1)
        pts = np.column_stack([us + (x0 + 0.5), vs + (y0 + 0.5)])
        centre, major, minor = principal_axes(pts)
        major, minor = self._refine_axis(sub == keep, (x0 + 0.5, y0 + 0.5), centre, major, minor)
        along = (pts - centre) @ major
        across = (pts - centre) @ minor
        trimmed = self._without_bump(pts, along, across)
        if trimmed is not None:  # the body's axes as an untrimmed region's: principal, refined on the long edges
            pts = trimmed
            area = len(pts)
            centre, major, minor = principal_axes(pts)
            kept: NDArray[np.bool_] = np.zeros(sub.shape, dtype=np.bool_)
            kept[(pts[:, 1] - (y0 + 0.5)).astype(int), (pts[:, 0] - (x0 + 0.5)).astype(int)] = True
            major, minor = self._refine_axis(kept, (x0 + 0.5, y0 + 0.5), centre, major, minor)
            along, across = (pts - centre) @ major, (pts - centre) @ minor
        low, high = across.min(), across.max()
        # the region's extent: pixel centres lie half a pixel inside its edges
        half_len = 0.5 * (along.max() - along.min() + 1.0)
        half_wid = 0.5 * (high - low + 1.0)
        # the box's centre is the middle of the extents (the silhouette model of the pipeline predicts that one)
        centre = centre + 0.5 * (along.max() + along.min()) * major + 0.5 * (high + low) * minor
        aspect = half_len / half_wid
        if not (self.aspect_range[0] <= aspect <= self.aspect_range[1]):
            return NotFound(f"region's aspect {aspect:.2f} is outside {self.aspect_range} (occluded or not the cup)")
        fill = area / (4.0 * half_len * half_wid)
        if fill < self.min_fill:
            return NotFound(f"region fills {fill:.2f} of its box, below min_fill={self.min_fill} (occluded?)")
        corners = np.array(
            [
                centre + half_len * major + half_wid * minor,
                centre - half_len * major + half_wid * minor,
                centre - half_len * major - half_wid * minor,
                centre + half_len * major - half_wid * minor,
            ]
        )
        shifted: FloatArray = corners.astype(np.float64) + np.asarray(offset, dtype=np.float64)
        box = BoxDetection(corners=shifted, area=area)
        # the handle: what lies beyond the body's sides (cut off by the opening, or a bump on it; the body's rounded
        # corners stay within them)
        hv, hu = np.nonzero(region.astype(bool))
        across_cut = (np.column_stack([hu + (x0 + 0.5), hv + (y0 + 0.5)]) - centre) @ minor
        beyond = across_cut[np.abs(across_cut) > half_wid + 1.0]
        if len(beyond) >= self.min_handle_pixels:
            axis = box.axis
            right = np.array([-axis[1], axis[0]])  # the image's right of the axis when it points up (v down)
            side = float(np.sign(np.median(beyond))) * float(np.sign(minor @ right))
            box = BoxDetection(corners=shifted, area=area, handle_side=int(side))
        return box


@dataclass(frozen=True)
class DarkCupDetector(RegionCupDetector):
    """
    The black cup of the paper: a pixel is the cup's when all its channels are dark.

    :param max_value: a pixel is dark when all its channels are below this (0..255)
    """

    max_value: int = 60
    what = "dark"

    def __post_init__(self) -> None:
        check_field_types(self)
        super().__post_init__()
        if not (0 < self.max_value <= 255):
            raise ValueError(f"max_value must be 1..255, got {self.max_value}")

    def mask(self, rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
        # OpenCV's range test: every channel in 0..max_value - 1, a twentieth of the cost of NumPy's max over axis 2
        low, high = np.zeros(3, np.uint8), np.full(3, self.max_value - 1, np.uint8)
        inside = np.asarray(cv2.inRange(np.ascontiguousarray(rgb), low, high), dtype=np.uint8)
        return np.bitwise_and(inside, 1, out=inside)  # 255 -> 1


@dataclass(frozen=True)
class ColourCupDetector(RegionCupDetector):
    """
    A cup of a saturated colour: a pixel is the cup's when its hue is near the cup's and it is saturated and
    bright enough. Shading changes a matt surface's brightness, not its hue, so one hue holds over the lit and
    the shaded side.

    :param hue_deg: the cup's hue, degrees (0 red, 120 green, 240 blue)
    :param hue_tolerance_deg: largest accepted hue difference, degrees
    :param min_saturation: smallest accepted saturation, 0..1 (the grey table and background have little)
    :param min_value: smallest accepted brightness, 0..1
    """

    hue_deg: float = 0.0
    hue_tolerance_deg: float = 15.0
    min_saturation: float = 0.4
    min_value: float = 0.1
    what = "cup-coloured"

    def __post_init__(self) -> None:
        check_field_types(self)
        super().__post_init__()
        if not (0.0 < self.hue_tolerance_deg < 90.0):
            raise ValueError(f"hue_tolerance_deg must lie in (0, 90), got {self.hue_tolerance_deg}")
        if not (0.0 < self.min_saturation < 1.0 and 0.0 <= self.min_value < 1.0):
            raise ValueError(
                f"min_saturation must lie in (0, 1) and min_value in [0, 1), got {self.min_saturation}, {self.min_value}"
            )

    def mask(self, rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
        hsv = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2HSV)  # OpenCV: H in 0..180, S and V in 0..255
        hue = hsv[..., 0].astype(np.float32) * 2.0
        diff = np.abs((hue - self.hue_deg + 180.0) % 360.0 - 180.0)
        ok = (
            (diff <= self.hue_tolerance_deg)
            & (hsv[..., 1] >= 255 * self.min_saturation)
            & (hsv[..., 2] >= 255 * self.min_value)
        )
        return ok.astype(np.uint8)


@dataclass(frozen=True)
class ShapeCupDetector(RegionCupDetector):
    """
    A cup of any colour (grey, white, patterned), found by its shape and depth: every pixel may be the cup's except
    the operator's skin, and the pipeline's ``where`` mask keeps only the pixels whose back-projected point lies in
    the operator's space (``PipelineConfig.workspace``) and off its depth edges (``PipelineConfig.depth_edge``), so
    the room, the table and objects elsewhere drop out whatever their colour; the region fitting and the size test
    against the depth are :class:`RegionCupDetector`'s.

    :param skin_hue_deg: (min, max) hue of the operator's skin, degrees (the scene's hand: about 22)
    :param skin_saturation: (min, max) saturation of the skin, 0..1 (the scene's hand: about 0.37)
    :param skin_min_value: smallest brightness of the skin, 0..1
    """

    skin_hue_deg: tuple[float, float] = (5.0, 45.0)
    skin_saturation: tuple[float, float] = (0.2, 0.6)
    skin_min_value: float = 0.3
    what = "cup-shaped"
    needs_depth = True

    def __post_init__(self) -> None:
        check_field_types(self)
        super().__post_init__()
        lo, hi = self.skin_saturation
        if not (0.0 <= lo <= hi <= 1.0) or self.skin_hue_deg[0] > self.skin_hue_deg[1]:
            raise ValueError(f"skin ranges must be (min, max), got {self.skin_hue_deg} and {self.skin_saturation}")

    def mask(self, rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
        hsv = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2HSV)
        hue = hsv[..., 0].astype(np.float32) * 2.0
        skin = (
            (hue >= self.skin_hue_deg[0])
            & (hue <= self.skin_hue_deg[1])
            & (hsv[..., 1] >= 255 * self.skin_saturation[0])
            & (hsv[..., 1] <= 255 * self.skin_saturation[1])
            & (hsv[..., 2] >= 255 * self.skin_min_value)
        )
        return (~skin).astype(np.uint8)


def detector_for_colour(rgba: tuple[float, float, float, float]) -> RegionCupDetector:
    """
    The detector of a cup of this colour: :class:`DarkCupDetector` for a dark cup, :class:`ColourCupDetector` at
    its hue for a saturated one.

    :param rgba: the cup's colour, 0..1 per channel (``CupConfig.rgba``)
    :raises ValueError: for a light, unsaturated cup (white, grey), which no colour rule tells from the scene's
        light grey surroundings
    """
    r, g, b = (float(c) for c in rgba[:3])
    high, low = max(r, g, b), min(r, g, b)
    if high < 0.2:
        return DarkCupDetector()
    saturation = (high - low) / high
    if saturation < 0.5:
        raise ValueError(
            f"no colour detector for a cup of rgb {(r, g, b)} (saturation {saturation:.2f}): a cup must be dark "
            "(every channel below 0.2) or saturated (saturation >= 0.5); pass your own CupDetector to perceive()"
        )
    hue, _, _ = colorsys.rgb_to_hsv(r, g, b)
    return ColourCupDetector(hue_deg=360.0 * hue)
