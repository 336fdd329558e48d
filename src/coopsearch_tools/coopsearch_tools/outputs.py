"""What a mission run leaves in its output folder: steps.csv, metrics.json, summary.png.

Shared by ``coopsearch run`` (in-process) and ``coopsearch launch`` (distributed),
so the two write the same files from the same records.  steps.csv holds only
simulated quantities; wall-clock timings go to metrics.json.
"""

from __future__ import annotations

import csv
import io
import json
import pathlib

import numpy as np

#: steps.csv's fixed columns, before three per agent (``agent_<i>_x_m``, ``_y_m``, ``_heading``)
STEP_COLUMNS = (
    'step',
    'state',
    'found_true',
    'found_false',
    'live_agents',
    'positives',
    'cells_sensed',
)


def steps_csv_text(records, n_agents: int) -> str:
    """One row per step; agent columns are empty for agents not taking part.

    Positions are written as ``repr(float)`` (the shortest text that reads back to the same
    double), so steps.csv is byte-identical for runs with the same trajectories.
    """
    buf = io.StringIO()
    # '\n' line ends: the csv module's default '\r\n' would change every file written so far
    writer = csv.writer(buf, lineterminator='\n')
    head = list(STEP_COLUMNS)
    for i in range(1, n_agents + 1):
        head += [f'agent_{i}_x_m', f'agent_{i}_y_m', f'agent_{i}_heading']
    writer.writerow(head)
    for r in records:
        row = [
            r.step,
            r.state.name,
            r.found_true,
            r.found_false,
            r.live_agents,
            r.positives,
            r.cells_sensed,
        ]
        per = {a: (x, y, h) for a, x, y, h in zip(r.agent_ids, r.x_m, r.y_m, r.heading_index)}
        for i in range(1, n_agents + 1):
            if i in per:
                x, y, h = per[i]
                row += [repr(float(x)), repr(float(y)), int(h)]
            else:
                row += ['', '', '']
        writer.writerow(row)
    return buf.getvalue()


def mission_summary(records, truth_cells, width: int) -> dict:
    """Simulated outcome of a mission (identical for run and launch)."""
    last = records[-1]
    all_found = next((r.step for r in records if r.found_true == r.n_targets), None)
    return {
        'outcome': last.state.name,
        'steps': last.step,
        'n_targets': last.n_targets,
        'found_true': last.found_true,
        'found_false': last.found_false,
        'time_to_find_all': all_found,
        'truth_cells': [[int(q) % width, int(q) // width] for q in truth_cells],
        'found_over_time': [r.found_true for r in records],
    }


def write_outputs(out: pathlib.Path, records, n_agents: int, summary: dict, extra: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / 'steps.csv').write_text(steps_csv_text(records, n_agents))
    (out / 'metrics.json').write_text(
        json.dumps({**summary, **extra}, indent=2, sort_keys=True) + '\n'
    )


def summary_png(
    path: pathlib.Path,
    mission,
    belief: np.ndarray | None,
    layer_names,
    truth_cells,
    trajectories: dict,
    found: list,
    title: str,
) -> None:
    """Two panels: the real targets' final maps (summed) and the explored terrain (the virtual
    target's map, or the uncertainty map), each with the regions, the truth and the
    trajectories."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    w, h, res = mission.grid.width, mission.grid.height, mission.grid.resolution_m
    names = list(layer_names)
    panels = [
        (
            'P(target), real targets summed',
            [k for k, n in enumerate(names) if n.startswith('target_')],
            'viridis',
        )
    ]
    second = (
        'uncertainty' if 'uncertainty' in names else ('virtual' if 'virtual' in names else None)
    )
    if second:
        panels.append(
            (
                'uncertainty' if second == 'uncertainty' else 'virtual target: dark = searched',
                [names.index(second)],
                'magma',
            )
        )
    # a Figure of our own on an Agg canvas: no pyplot state, no GUI backend, safe in a library
    fig = Figure(figsize=(6.2 * len(panels), 5.6), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(panels), squeeze=False)
    for ax, (label, layers, cmap) in zip(axes[0], panels):
        if belief is not None and layers:
            img = belief[layers].sum(axis=0)
            # the explored-terrain panel: a few cells with detections would take the whole colour
            # range, so it is scaled to the 99th percentile (those cells saturate)
            top = float(img.max()) if cmap == 'viridis' else float(np.percentile(img, 99))
            im = ax.imshow(
                img,
                origin='lower',
                extent=(0, w * res, 0, h * res),
                cmap=cmap,
                vmin=0.0,
                vmax=max(top, 1e-12),
            )
            fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label=label)
        for c0, r0, nc, nr in mission.targets.regions:
            ax.add_patch(
                Rectangle(
                    (c0 * res, r0 * res), nc * res, nr * res, fill=False, ec='white', ls='--', lw=1
                )
            )
        tx = [(q % w + 0.5) * res for q in truth_cells]
        ty = [(q // w + 0.5) * res for q in truth_cells]
        ax.plot(tx, ty, '*', ms=14, mfc='red', mec='white', label='true target')
        for f in found:
            ax.plot(
                (f['cell'] % w + 0.5) * res,
                (f['cell'] // w + 0.5) * res,
                'o',
                ms=12,
                mfc='none',
                mec='lime' if f['true'] else 'orange',
                mew=2,
            )
        styles = ['-', ':', '--', '-.']
        for k, (i, pts) in enumerate(sorted(trajectories.items())):
            pts = np.asarray(pts)
            ax.plot(pts[:, 0], pts[:, 1], styles[k % 4], color='white', lw=1.3)
            ax.plot(pts[0, 0], pts[0, 1], '>', color='white', ms=8)
            ax.annotate(f'{i}', pts[-1], color='white', fontsize=9)
        ax.set_xlim(0, w * res)
        ax.set_ylim(0, h * res)
        ax.set_xlabel('x [m]')
        ax.set_ylabel('y [m]')
        ax.legend(loc='upper right', fontsize=8)
    fig.suptitle(
        title + '   (ring: declared found; green = true cell, orange = wrong cell)', fontsize=10
    )
    fig.tight_layout()
    fig.savefig(path)
