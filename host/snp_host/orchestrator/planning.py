"""From a depth frame to a PlanSummary in the station frame, per method.

FP needs no planner (a fixed point, yaw 90); GI and SnP call `snp_host.planner.plan`.
This is the one module that knows the planner's API.

The planner sees only the pile region: pixels outside the container interior (or the
picking area), shrunk by `planner.roi_margin_mm`, are marked unknown. Unknown is never
free for the plates and never target material, so container walls block the plates
without being mistaken for the top of the pile.
"""

from __future__ import annotations

import time

import numpy as np

from snp_host.config import StationConfig
from snp_host.interfaces import DepthFrame, image_theta_to_yaw_deg, pixel_to_station_mm
from snp_host.orchestrator.records import Method, PlanSummary


class NoPickError(Exception):
    """The planner found no valid pick; the message is its reason."""


def pile_region(cfg: StationConfig, pile: str) -> tuple[tuple[float, float], tuple[float, float]]:
    """(centre, size) in mm of the region the pile lies in, shrunk by the ROI margin."""
    g, m = cfg.geometry, cfg.planner.roi_margin_mm
    if pile == "container":
        c, s = g.container_center_mm, g.container_size_mm[:2]
    else:
        c, s = g.picking_area_center_mm, g.picking_area_size_mm
    return (float(c[0]), float(c[1])), (max(float(s[0]) - 2 * m, 1.0), max(float(s[1]) - 2 * m, 1.0))


def roi_mask(frame: DepthFrame, cfg: StationConfig, pile: str) -> np.ndarray:
    """True where a pixel (seen at the surface) lies inside the pile region."""
    k = frame.intrinsics
    h, w = frame.depth_mm.shape
    xs = (np.arange(w) - k.cx) * frame.surface_mm / k.fx
    ys = -(np.arange(h) - k.cy) * frame.surface_mm / k.fy
    (cx, cy), (sx, sy) = pile_region(cfg, pile)
    return (np.abs(ys - cy)[:, None] <= sy / 2) & (np.abs(xs - cx)[None, :] <= sx / 2)


def _heights(frame: DepthFrame, cfg: StationConfig, pile: str):  # -> HeightMap
    from snp_host.planner import HeightMap, heightmap_from_frame

    hm = heightmap_from_frame(frame)
    return HeightMap(hm.height_mm, hm.mm_per_px, hm.valid & roi_mask(frame, cfg, pile))


def insertion_mm(cfg: StationConfig, material: str) -> float:
    """Plate-tip depth below the pile's top for this material (0 = down to the floor)."""
    m = cfg.material(material).insertion_mm
    return cfg.planner.insertion_mm if m is None else m


def fixed_point_plan(frame: DepthFrame, cfg: StationConfig, pile: str, material: str) -> PlanSummary:
    """FP: the pile's fixed centre (container or picking area centre), yaw 90, no spread."""
    from snp_host.planner.scene import pile_top_mm

    hm = _heights(frame, cfg, pile)
    # The planner's robust top, so an insertion depth means the same for FP as for GI and
    # SnP (the raw maximum is a single-pixel spike as often as the pile: session 22).
    top = max(pile_top_mm(hm), 0.0)
    ins = insertion_mm(cfg, material)
    tip = max(top - ins if ins > 0 else 0.0, cfg.planner.min_tip_z_mm)
    (cx, cy), _ = pile_region(cfg, pile)
    return PlanSummary(x_mm=cx, y_mm=cy, yaw_deg=90.0, tip_z_mm=tip, top_z_mm=top)


def planner_plan(frame: DepthFrame, cfg: StationConfig, method: Method, aperture_mm: float,
                 pile: str, material: str, overlay_path: str | None = None) -> PlanSummary:
    """GI or SnP: run the vision planner on the frame; NoPickError if there is no pick."""
    from snp_host import planner

    t0 = time.perf_counter()
    hm = _heights(frame, cfg, pile)
    gripper = planner.GripperGeometry(plate_width_mm=cfg.gripper.plate_width_mm,
                                      plate_thickness_mm=cfg.gripper.plate_thickness_mm,
                                      max_aperture_mm=cfg.gripper.max_aperture_mm)
    ins = insertion_mm(cfg, material)
    result = planner.plan(hm, gripper, aperture_mm, ins if ins > 0 else None,
                          cfg.planner.orientations, sigma_mm=cfg.planner.gaussian_sigma_mm,
                          noise_mm=cfg.planner.noise_mm)
    planner_ms = (time.perf_counter() - t0) * 1e3
    if overlay_path is not None:
        from snp_host.planner.overlay import render_overlay

        render_overlay(hm, result, overlay_path, gripper, sigma_mm=cfg.planner.gaussian_sigma_mm,
                       noise_mm=cfg.planner.noise_mm)
    if result.pick is None:
        raise NoPickError(result.reason or "no pick")
    p = result.pick
    x_mm, y_mm = pixel_to_station_mm(frame, p.x_px, p.y_px, p.top_mm)
    spread = None
    if method is not Method.GI and result.spread_axis_deg is not None:
        # The spread axis only where the plates fit along it at u; else spread along theta.
        axis = result.spread_axis_deg if result.spread_valid else p.theta_deg
        spread = image_theta_to_yaw_deg(axis)
    ent = result.entanglement
    return PlanSummary(
        x_mm=float(x_mm), y_mm=float(y_mm), yaw_deg=image_theta_to_yaw_deg(p.theta_deg),
        tip_z_mm=max(float(p.tip_mm), cfg.planner.min_tip_z_mm), top_z_mm=float(result.top_mm),
        x_px=float(p.x_px), y_px=float(p.y_px), score=float(p.score), spread_yaw_deg=spread,
        entanglement_px=None if ent is None else (float(ent.x_px), float(ent.y_px)),
        planner_ms=planner_ms,
    )

