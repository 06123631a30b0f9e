"""PNG plots of a demonstration, the counterparts of the seed's Figures 2.3 and 2.1
(matplotlib, imported with this module only: ``knowexec.knowledge.demos`` does not load it).

``recording.png`` (Figure 2.3): the end effector's x, y, z, its roll, pitch, yaw, the
sensed forces and torques over time, and below them the top-camera images of the dough
at the beginning and end of every rolling sequence. ``dough_evolution.png``
(Figure 2.1): the dough seen from the top after each roll, with its perceived contour,
centroid, principal directions and area.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no screen needed
import matplotlib.pyplot as plt
import numpy as np

from .demonstration import Demonstration
from .format import PhaseLabel

_ROWS = (
    ("position (m)", ("x", "y", "z")),
    ("orientation (rad)", ("roll", "pitch", "yaw")),
    ("force (N)", ("fx", "fy", "fz")),
    ("torque (N m)", ("tx", "ty", "tz")),
)
_PHASE_COLOURS = {"reach": "#4c72b0", "roll": "#dd8452", "back": "#55a868"}


def plot_recording(demo: Demonstration, path: Path, labels: Sequence[PhaseLabel] = (),
                   title: str = "") -> Path:
    """Figure 2.3: the twelve recorded variables and the dough images of ``demo``.

    ``labels`` (the teacher's ground truth, optional) shade the phases so a reader can
    check a segmentation by eye; the learners never see them.
    """
    images = [im for im in demo.images if im.pixels is not None]
    n_img = len(images)
    fig = plt.figure(figsize=(11, 10 if n_img else 8.5))
    grid = fig.add_gridspec(5 if n_img else 4, max(n_img, 1),
                            height_ratios=[1, 1, 1, 1, 1.1][: 5 if n_img else 4])
    axes = [fig.add_subplot(grid[r, :]) for r in range(4)]
    for ax in axes[1:]:
        ax.sharex(axes[0])
    for ax, (label, names) in zip(axes, _ROWS):
        for name in names:
            ax.plot(demo.t, demo.channel(name), label=name, linewidth=1.0)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=3)
        for lab in labels:
            ax.axvspan(lab.t_start, lab.t_end, color=_PHASE_COLOURS.get(lab.phase, "grey"),
                       alpha=0.08, linewidth=0)
        for im in images:
            ax.axvline(im.t, color="grey", linestyle=":", linewidth=0.7)
    axes[-1].set_xlabel("time (s)")
    if labels:
        handles = [plt.Rectangle((0, 0), 1, 1, color=c, alpha=0.3) for c in _PHASE_COLOURS.values()]
        axes[0].legend(handles=[*axes[0].get_legend_handles_labels()[0], *handles],
                       labels=[*"xyz", *(f"{p} (teacher)" for p in _PHASE_COLOURS)],
                       fontsize=7, loc="upper right", ncol=6)
    for i, im in enumerate(images):
        ax = fig.add_subplot(grid[4, i])
        ax.imshow(im.pixels)
        ax.set_title(f"roll {im.roll} {im.label}\nt = {im.t:.1f} s", fontsize=7)
        ax.axis("off")
    fig.suptitle(title or f"{demo.name}: recorded demonstration (cf. seed Figure 2.3)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_dough_evolution(frames: Sequence[tuple[np.ndarray, dict]], path: Path,
                         title: str = "") -> Path:
    """Figure 2.1: the dough from the top, one panel per image in ``frames``.

    Each frame is ``(pixels, info)``; ``info`` may hold ``label`` (panel title),
    ``area`` (m^2), ``contour_px`` ((M, 2) pixel points), ``centroid_px`` (2,) and
    ``axes_px`` ((2, 2) columns: 1st and 2nd principal direction as pixel offsets).
    """
    n = len(frames)
    cols = min(n, 5)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 2.3 * rows + 0.5), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (pixels, info) in zip(axes.ravel(), frames):
        ax.imshow(pixels)
        contour = info.get("contour_px")
        if contour is not None and len(contour):
            c = np.vstack([contour, contour[:1]])
            ax.plot(c[:, 0], c[:, 1], color="#c44e52", linewidth=0.9)
        centre = info.get("centroid_px")
        pcs = info.get("axes_px")
        if centre is not None and pcs is not None:
            for k, colour in ((0, "#4c72b0"), (1, "#55a868")):
                d = pcs[:, k]
                ax.plot([centre[0] - d[0], centre[0] + d[0]], [centre[1] - d[1], centre[1] + d[1]],
                        color=colour, linewidth=1.0)
        text = info.get("label", "")
        if info.get("area") is not None:
            text += f"\narea {info['area'] * 1e4:.0f} cm²"
        ax.set_title(text, fontsize=8)
    fig.suptitle(title or "dough seen from the top camera (cf. seed Figure 2.1)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
