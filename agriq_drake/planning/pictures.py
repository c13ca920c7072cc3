"""Pictures of the manipulability maps and of a base placement (paper Fig. 6 and 8).

Both functions draw a :class:`~agriq_drake.planning.manipulability_map.SliceMap`
in its plane x = plane_x of {O}, seen from +i_O: j_O (along the row) to the
right, k_O up, metres. They use matplotlib's Agg canvas directly (no pyplot, no
display, no global backend switch) and write a PNG.

``figure_6(map, path)``
    Two panels like the paper's Fig. 6: (a) the best c = 1/kappa, (b) the best
    c_mod, on one colour scale. Cells the arm cannot reach with the target's
    orientation are grey. Contours at 0.5 (blue) and 0.6 (red), as the paper's
    areas, and, on the c_mod panel, at the map's c_mod_min (white, dashed); the
    reachable region's outline in black. The black dot is the arm's shoulder
    (projected on the slice); the inset triad is the end effector's orientation:
    arrows are x_E (red), y_E (green), z_E (blue) projected on the slice, a
    circled dot an axis pointing at the viewer (+i_O), a circled cross one
    pointing away (-i_O).

``figure_8(map_before, placement, path, map_after=None)``
    The placement like the paper's Fig. 8b: on the c_mod map, the reachable
    region (red outline), the optimal area c_mod > c_mod_min (grey outline), the
    manipulability barycenter C (eq. 29, white plus) and the target P (red star),
    before the base moves and after. The "after" panel shows the map moved and
    rotated with the base. Without ``map_after`` it is the before-map's cells
    carried by X_OR(q_P_final) X_OR(q_P_initial)^-1: exactly the paper's
    assumption that the map is fixed to {R} (Fig. 7). With ``map_after`` (a map
    recomputed for q_P_final) that true map is drawn, and the carried outlines
    are overlaid dashed, so the difference the paper's assumption makes (the
    target's orientation seen from {R} changes with gamma) is visible. When the
    plan is infeasible or needs no motion there is only the "before" panel.

An empty map (no cell, or no reachable cell) raises ``ValueError``.
"""

import math
import pathlib
import textwrap

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch
import matplotlib

from agriq_drake.kinematics.whole_body import default_kinematics

CMAP = matplotlib.colormaps["viridis"].with_extremes(bad="0.82")
# Fig. 8: a light map so that the outlines and markers stand out.
PLACEMENT_CMAP = matplotlib.colormaps["YlGnBu"].with_extremes(bad="0.9")
LEVEL_COLOURS = {0.5: "tab:blue", 0.6: "red"}
REACHABLE_COLOUR = "red"  # Fig. 8b: "the red line"
OPTIMAL_COLOUR = "0.3"  # Fig. 8b: "inside the gray line"
AXIS_COLOURS = ("red", "green", "blue")  # x_E, y_E, z_E
OBLIQUE = 0.5 * math.cos(math.radians(45.0))  # i_O in the oblique inset
DPI = 110


# ----------------------------------------------------------------------------------
# Figure 6.


def figure_6(map, path, *, kinematics=None):
    """Draw the c and c_mod maps of ``map`` side by side (paper Fig. 6); return ``path``.

    Parameters
    ----------
    map : SliceMap
        Computed with ``with_c=True`` (the c panel needs it).
    path : str or path-like
        PNG to write; its folder is created if missing.
    """
    kinematics = kinematics or default_kinematics()
    _check_map(map, "map")
    if not np.any(map.c[map.reachable] > 0.0):
        raise ValueError("map: c is zero on every reachable cell; compute the map with with_c=True")
    fig = Figure(figsize=(12.5, 5.6), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    vmax = _colour_top(map.c[map.reachable], map.c_mod[map.reachable])
    grid = _Grid(map)
    shoulder = _shoulder(kinematics, map.q_P)
    panels = ((axes[0], map.c, "(a) best c = 1/\u03ba", ()),
              (axes[1], map.c_mod, "(b) best $c_{mod}$ (joint limits penalised)", (map.c_mod_min,)))
    for ax, values, title, extra in panels:
        mesh = ax.pcolormesh(grid.Y, grid.Z, np.ma.masked_where(~map.reachable, values), cmap=CMAP,
                             vmin=0.0, vmax=vmax, shading="flat", edgecolors="none", antialiased=False)
        _outline(ax, grid, map.reachable, colors="black", linewidths=1.0)
        for level in (0.5, 0.6):
            _level(ax, grid, values, map.reachable, level, colors=LEVEL_COLOURS[level], linewidths=1.8)
        for level in extra:
            _level(ax, grid, values, map.reachable, level, colors="white", linewidths=1.6, linestyles="--")
        ax.plot(shoulder[1], shoulder[2], "o", color="black", markeredgecolor="white", markersize=8)
        _orientation_inset(ax, map.R_OT)
        ax.set_title(f"{title}\n{_area_text(values, map.reachable, sorted({0.5, 0.6, *extra}))}", fontsize=10.5)
        _decorate(ax)
    fig.colorbar(mesh, ax=axes, shrink=0.85, label="manipulability index (1 = isotropic)")
    handles = [Line2D([], [], color="black", lw=1.0, label="reachable with the orientation"),
               Line2D([], [], color=LEVEL_COLOURS[0.5], lw=1.8, label="0.5"),
               Line2D([], [], color=LEVEL_COLOURS[0.6], lw=1.8, label="0.6"),
               Line2D([], [], color="white", lw=1.6, ls="--", label=f"$c_{{mod,min}}$ = {map.c_mod_min:g}"),
               Line2D([], [], ls="none", marker="o", color="black", markeredgecolor="white",
                      label=f"shoulder (x = {round(shoulder[0], 2) + 0.0:.2f} m)"),
               Line2D([], [], ls="none", marker="s", markersize=9, color=CMAP.get_bad(), label="not reachable")]
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=9,
               facecolor="0.93")
    fig.suptitle(f"Manipulability over the slice x = {map.plane_x:.2f} m of {{O}}, fixed end-effector "
                 f"orientation; base {_base_text(map.q_P)}", fontsize=12)
    return _save(fig, path)


# ----------------------------------------------------------------------------------
# Figure 8.


def figure_8(map_before, placement, path, map_after=None, *, target=None, kinematics=None):
    """Draw a base placement over its maps (paper Fig. 8b); return ``path``.

    Parameters
    ----------
    map_before : SliceMap
        The target orientation's map for ``placement.q_P_initial``.
    placement : Placement
    path : str or path-like
        PNG to write; its folder is created if missing.
    map_after : SliceMap, optional
        The map recomputed for ``placement.q_P_final``; without it the "after"
        panel carries the before-map with the base (the paper's assumption).
    target : array-like (3,) or (4, 4), optional
        The target P in {O}. Needed for an infeasible placement; a feasible one
        gives it (X_OR(q_P_final) X_RT).
    """
    kinematics = kinematics or default_kinematics()
    _check_map(map_before, "map_before")
    if not np.allclose(map_before.q_P, placement.q_P_initial):
        raise ValueError("map_before: expected the map for placement.q_P_initial, received one for "
                         f"q_P = {np.round(map_before.q_P, 4).tolist()}")
    if map_after is not None:
        _check_map(map_after, "map_after")
        if not np.allclose(map_after.q_P, placement.q_P_final):
            raise ValueError("map_after: expected the map for placement.q_P_final, received one for "
                             f"q_P = {np.round(map_after.q_P, 4).tolist()}")
    P = _target_position(target, placement, kinematics)
    C = placement.barycenter if placement.barycenter is not None else map_before.barycenter()
    moved = placement.feasible and placement.mode != "none"
    fig = Figure(figsize=(12.5, 6.0) if moved else (7.2, 6.4), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(1, 2 if moved else 1, sharex=True, sharey=True))
    maps = [map_before] + ([map_after] if map_after is not None else [])
    vmax = _colour_top(*(m.c_mod[m.reachable] for m in maps))
    before = _Grid(map_before)
    mesh = _placement_panel(axes[0], map_before, before, vmax, C, P, _shoulder(kinematics, map_before.q_P))
    axes[0].set_title(f"before: y1 = {placement.q_P_initial[1]:+.3f} m, "
                      f"\u03b3 = {math.degrees(placement.q_P_initial[4]):.2f}\u00b0", fontsize=11)
    bounds = [before.bounds()]
    if moved:
        T = kinematics.X_OR(placement.q_P_final) @ np.linalg.inv(kinematics.X_OR(placement.q_P_initial))
        carried = before.transformed(T)
        C_after = None if C is None else T[:3, :3] @ C + T[:3, 3]
        shoulder_after = _shoulder(kinematics, placement.q_P_final)
        if map_after is None:
            _placement_panel(axes[1], map_before, carried, vmax, C_after, P, shoulder_after)
            how = "map carried with {R}: the paper's assumption"
        else:
            after = _Grid(map_after)
            _placement_panel(axes[1], map_after, after, vmax, None, P, shoulder_after)
            _outline(axes[1], carried, map_before.reachable, colors=REACHABLE_COLOUR, linewidths=1.0,
                     linestyles="--")
            _outline(axes[1], carried, map_before.optimal, colors=OPTIMAL_COLOUR, linewidths=1.4,
                     linestyles="--")
            if C_after is not None:
                _mark_C(axes[1], C_after)
            bounds.append(after.bounds())
            how = "map recomputed for the new base state"
        bounds.append(carried.bounds())
        axes[1].set_title(f"after: s = {placement.s:+.3f} m, \u03b3 = {math.degrees(placement.gamma):.2f}\u00b0"
                          f"\n({how})", fontsize=11)
    if P is not None:
        bounds.append(np.array([P[1], P[1], P[2], P[2]]))
    bounds = np.array(bounds)
    lo_y, hi_y, lo_z, hi_z = bounds[:, 0].min(), bounds[:, 1].max(), bounds[:, 2].min(), bounds[:, 3].max()
    margin = 0.03 * max(hi_y - lo_y, hi_z - lo_z)
    for ax in axes:
        _decorate(ax)
        ax.set_xlim(lo_y - margin, hi_y + margin)
        ax.set_ylim(lo_z - margin, hi_z + margin)
    fig.colorbar(mesh, ax=axes, shrink=0.85, label="best $c_{mod}$")
    handles = [Line2D([], [], color=REACHABLE_COLOUR, lw=1.6, label="reachable with the orientation"),
               Line2D([], [], color=OPTIMAL_COLOUR, lw=2.4,
                      label=f"optimal area, $c_{{mod}}$ > {map_before.c_mod_min:g}"),
               Line2D([], [], ls="none", marker="P", color="white", markeredgecolor="black", markersize=10,
                      label="barycenter C (eq. 29)" + ("; after: carried with {R}" if moved else "")),
               Line2D([], [], ls="none", marker="*", color="red", markeredgecolor="black", markersize=13,
                      label="target P"),
               Line2D([], [], ls="none", marker="o", color="black", markeredgecolor="white", label="shoulder")]
    if moved and map_after is not None:
        handles.append(Line2D([], [], color="0.3", lw=1.2, ls="--", label="before-map carried with {R}"))
    fig.legend(handles=handles, loc="outside lower center", ncols=3 if moved else 2, fontsize=9,
               facecolor="0.93")
    fig.suptitle(_placement_text(placement, map_before.c_mod_min, wide=moved), fontsize=12)
    return _save(fig, path)


def _placement_panel(ax, m, grid, vmax, C, P, shoulder):
    mesh = ax.pcolormesh(grid.Y, grid.Z, np.ma.masked_where(~m.reachable, m.c_mod), cmap=PLACEMENT_CMAP,
                         vmin=0.0, vmax=vmax, shading="flat", edgecolors="none", antialiased=False)
    _outline(ax, grid, m.reachable, colors=REACHABLE_COLOUR, linewidths=1.6)
    _outline(ax, grid, m.optimal, colors=OPTIMAL_COLOUR, linewidths=2.4)
    ax.plot(shoulder[1], shoulder[2], "o", color="black", markeredgecolor="white", markersize=7)
    if C is not None:
        _mark_C(ax, C)
    if P is not None:
        ax.plot(P[1], P[2], "*", color="red", markeredgecolor="black", markersize=17, zorder=5)
    return mesh


def _mark_C(ax, C):
    ax.plot(C[1], C[2], "P", color="white", markeredgecolor="black", markersize=12, zorder=4)


def _placement_text(placement, c_mod_min, wide):
    if not placement.feasible:
        head = f"no placement (mode {placement.mode}, $c_{{mod,min}}$ = {c_mod_min:g})"
    elif placement.mode == "none":
        head = f"no base motion needed: predicted $c_{{mod}}$ at P = {placement.c_mod:.3f}"
    else:
        head = (f"mode {placement.mode}: s = {placement.s:+.3f} m, \u03b3 = {math.degrees(placement.gamma):.2f}\u00b0,"
                f" predicted $c_{{mod}}$ at P = {placement.c_mod:.3f}")
    reason = textwrap.fill(placement.reason.replace("$", r"\$"), 110 if wide else 70)
    return f"{head}\n{reason}"


def _target_position(target, placement, kinematics):
    if target is not None:
        target = np.asarray(target, dtype=float)
        P = target[:3, 3] if target.shape == (4, 4) else target
        if P.shape != (3,) or not np.all(np.isfinite(P)):
            raise ValueError(f"target: expected a finite position (3,) or pose (4, 4), received {target.tolist()}")
        return P
    if placement.feasible:
        return (kinematics.X_OR(placement.q_P_final) @ placement.X_RT)[:3, 3]
    return None


# ----------------------------------------------------------------------------------
# Shared drawing.


class _Grid:
    """Cell corners (for pcolormesh) and padded cell centres (for outlines) of a map, in {O}."""

    def __init__(self, m, points=None):
        self.plane_x = m.plane_x
        if points is None:
            y, z = np.asarray(m.y, float), np.asarray(m.z, float)
            step = _step(y, z)
            corners = np.stack(np.meshgrid(_edges(y, step), _edges(z, step)), axis=-1)
            padded = np.stack(np.meshgrid(_pad(y, step), _pad(z, step)), axis=-1)
            points = [np.concatenate([np.full(a.shape[:-1] + (1,), m.plane_x), a], axis=-1)
                      for a in (corners, padded)]
        self.corners, self.padded = points

    def transformed(self, T):
        return _Grid(self, [p @ T[:3, :3].T + T[:3, 3] for p in (self.corners, self.padded)])

    @property
    def Y(self):
        return self.corners[..., 1]

    @property
    def Z(self):
        return self.corners[..., 2]

    def bounds(self):
        return np.array([self.Y.min(), self.Y.max(), self.Z.min(), self.Z.max()])


def _step(y, z):
    for v in (y, z):
        if v.size > 1:
            return float(abs(v[1] - v[0]))
    return 0.01


def _edges(v, step):
    return np.concatenate([v - 0.5 * step, v[-1:] + 0.5 * step])


def _pad(v, step):
    return np.concatenate([v[:1] - step, v, v[-1:] + step])


def _outline(ax, grid, mask, **style):
    """Outline of a boolean region; padded so it closes along the edge of the explored grid."""
    if not np.any(mask):
        return
    values = np.pad(mask.astype(float), 1)
    ax.contour(grid.padded[..., 1], grid.padded[..., 2], values, levels=[0.5], **style)


def _level(ax, grid, values, reachable, level, **style):
    """Contour of a map quantity at ``level`` (unreachable cells count as 0)."""
    data = np.where(reachable, values, 0.0)
    if data.max() <= level:
        return
    ax.contour(grid.padded[..., 1], grid.padded[..., 2], np.pad(data, 1), levels=[level], **style)


def _area_text(values, reachable, levels):
    """'max 0.52; > 0.5 on 5% of the reachable cells, > 0.6 on none'."""
    inside = values[reachable]
    parts = []
    for level in levels:
        share = float(np.mean(inside > level))
        parts.append(f"> {level:g} on " + (f"{100.0 * share:.0f}%" if share > 0.0 else "none"))
    return f"max {inside.max():.3f}; " + ", ".join(parts) + " of the reachable cells"


def _colour_top(*values):
    top = max(float(v.max()) for v in values if v.size)
    return max(0.1, math.ceil(top * 10.0) / 10.0)


def _decorate(ax):
    ax.set_aspect("equal")
    ax.set_xlabel("y in {O}, along the row (m)")
    ax.set_ylabel("z in {O} (m)")
    ax.grid(True, color="0.6", lw=0.4, alpha=0.5)


def _orientation_inset(ax, R_OT):
    """The end effector's axes in a small oblique view at the top left.

    Cabinet projection: j_O to the right, k_O up, i_O (towards the viewer of the
    slice) drawn at half length down-left; grey axes are {O}'s, red/green/blue
    are x_E, y_E, z_E.
    """
    inset = ax.inset_axes([0.012, 0.69, 0.27, 0.27])
    inset.set_xlim(-1.3, 1.5)
    inset.set_ylim(-1.35, 1.45)
    inset.set_aspect("equal")
    inset.set_xticks([])
    inset.set_yticks([])
    inset.set_facecolor("white")
    inset.set_title("{E} in {O}", fontsize=8, pad=2)

    def screen(v):
        return np.array([v[1] - OBLIQUE * v[0], v[2] - OBLIQUE * v[0]])

    # {O}'s axes grey, labelled beside the arrow (an E axis along one keeps its label at the tip).
    axes = [(np.eye(3)[k], "0.6", name, 0.9, True) for k, name in enumerate(("$i_O$", "$j_O$", "$k_O$"))]
    axes += [(a, colour, f"${name}_E$", 1.8, False)
             for a, colour, name in zip(np.asarray(R_OT, float).T, AXIS_COLOURS, "xyz")]
    e_tips = [screen(a) for a in np.asarray(R_OT, float).T]

    def clearance(point):  # distance to the nearest E arrow
        return min(np.linalg.norm(point - np.clip(point @ t / max(t @ t, 1e-12), 0.0, 1.0) * t) for t in e_tips)

    for vector, colour, name, width, beside in axes:
        tip = screen(vector)
        inset.add_patch(FancyArrowPatch((0, 0), tuple(tip), arrowstyle="-|>", mutation_scale=9, color=colour,
                                        lw=width, shrinkA=0, shrinkB=0))
        length = np.linalg.norm(tip)
        if length < 1e-9:
            at = np.array([0.2, 0.2])
        elif beside:
            side = 0.28 * np.array([-tip[1], tip[0]]) / length
            at = max((0.75 * tip + side, 0.75 * tip - side), key=clearance)
        else:
            at = tip * (1.0 + 0.24 / length)
        inset.text(*at, name, color=colour, fontsize=8.5, ha="center", va="center")


def _shoulder(kinematics, q_P):
    X_OR = kinematics.X_OR(q_P)
    return X_OR[:3, :3] @ kinematics.arm.shoulder + X_OR[:3, 3]


def _base_text(q_P):
    x1, y1, phi1, delta, gamma = np.asarray(q_P, float)
    return (f"x1 = {x1:.2f} m, y1 = {y1:.2f} m, \u03c61 = {math.degrees(phi1):.1f}\u00b0, "
            f"\u03b4 = {math.degrees(delta):.1f}\u00b0, \u03b3 = {math.degrees(gamma):.1f}\u00b0")


def _check_map(m, name):
    try:
        y, z = np.asarray(m.y, float), np.asarray(m.z, float)
        shape = (z.size, y.size)
        ok = all(np.shape(a) == shape for a in (m.c_mod, m.c, m.reachable))
    except (AttributeError, TypeError) as error:
        raise ValueError(f"{name}: expected a SliceMap, received {type(m).__name__} ({error})") from None
    if not ok:
        raise ValueError(f"{name}: expected c_mod, c and reachable of shape (nz, ny) = {shape}, received "
                         f"{np.shape(m.c_mod)}, {np.shape(m.c)}, {np.shape(m.reachable)}")
    if y.size == 0 or z.size == 0:
        raise ValueError(f"{name}: the map is empty (no cell); nothing to draw")
    if not np.any(m.reachable):
        raise ValueError(f"{name}: the map is empty: no cell of the slice x = {m.plane_x:.3f} m is reachable "
                         "with the target's orientation; nothing to draw")


def _save(fig, path):
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")
    return path
