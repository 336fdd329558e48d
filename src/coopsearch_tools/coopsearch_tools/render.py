"""Animate a recorded mission of any chapter from its bag alone: ``coopsearch render``.

One frame per mission step, from the start to the final step, each drawn in the ``map`` frame
from what the bag recorded (never by re-running the mission).  The chapter is told by the
bag's topics (:data:`CHAPTERS`: the simulator's metrics topic of chapters 4, 5 and 6; neither
means a chapter 2-3 search), and each chapter has its reader and its frames:

* chapters 2-3 (this module): a search of N steps gives N + 1 frames.  Each shows one agent's
  maps (its ``belief``, the latest one published at or before the step) on a log scale
  (:func:`log_map`: light = a target is likely there, dark = searched); the targets'
  uncertainty regions (dashed, from the agent's ``markers`` when the bag has them); the true
  targets (white stars, ``/mission/targets``); every agent's position (a disc in its colour)
  and its trail so far, from ``/mission/status`` (the simulator's truth, one record per
  step); the targets declared found so far, from the agents' actions (rings: green where a
  true target lies in the cell, orange where none does), and the simulator's count in the
  title;
* chapter 4 (:mod:`coopsearch_tools.render_coverage`): one frame per ``/metrics/coverage``
  record: the search team as above, the service agents (squares) with trails, and their
  Voronoi partition (4-3);
* chapter 5 (:mod:`coopsearch_tools.render_hex`): one frame per ``/metrics/hex`` step: the hex
  grid, obstacles, bases, each agent's region, headings, fuel and mode, found cells;
* chapter 6 (:mod:`coopsearch_tools.render_vorsearch`): one frame per ``/metrics/vorsearch``
  scan: the uncertainty density, the agents' limited-range cells, sensing discs and trails,
  E, the smallest pair distance and the collisions.

Like :mod:`coopsearch_tools.results`, the bag is read with ``rosbags.highlevel.AnyReader``
(message definitions from the bag), so rendering needs neither rclpy nor a sourced workspace.
Two constants of chapters 5 and 6 are in no message (the hex grid's size, the sensor's
``gamma0``): those readers take them from the ``config.yaml`` that ``coopsearch launch`` writes
beside the bag (:func:`mission_beside`).  Frames are drawn with matplotlib (Agg) into numpy
arrays; a GIF is written by Pillow, an MP4 by the ffmpeg that the ``imageio-ffmpeg`` package
ships (requirements.txt).

Every agent is drawn as a solid, edge-less marker in :func:`agent_colour` (its inner pixels
are exactly that colour; nothing else in a frame is drawn in it at full opacity), so a frame
can be checked against the bag's positions pixel by pixel.
"""

from __future__ import annotations

import importlib
import pathlib
import sys
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from coopsearch_agent import topics
from coopsearch_agent.readers import ConversionError, belief_layers
from coopsearch_sim.core.world import FINAL_STATES
from coopsearch_sim.readers import status_from_msg, targets_from_msg

#: Output formats by file extension.
FORMATS = ('.gif', '.mp4')
#: Frames per second a GIF can hold: its frame delay is in hundredths of a second, and
#: viewers slow delays under 20 ms down to 100 ms.
FPS_RANGE = (1, 30)
#: Frame width and height [px]: even (yuv420p MP4 needs even sides), within these bounds.
SIZE_RANGE = (160, 4000)
DEFAULT_SIZE = (720, 720)
DEFAULT_FPS = 5
DPI = 100
#: The darkest value of a frame's map: log10 of a probability (or uncertainty) this small.
LOG_FLOOR = -6.0
#: How the chapter of a bag is told: (topic that marks it, module that draws it, what it is).
#: A bag with none of these topics is a chapter 2-3 search (drawn by this module).
CHAPTERS = (
    (topics.METRICS_COVERAGE, 'render_coverage', 'chapter 4 (search and service coverage)'),
    (topics.METRICS_HEX, 'render_hex', 'chapter 5 (hex grid)'),
    (topics.METRICS_VORSEARCH, 'render_vorsearch', 'chapter 6 (continuous Voronoi search)'),
)
SEARCH = 'a chapter 2-3 search mission'
#: Colours of agents 1, 2, ... (matplotlib's tab10, as the viewers' AGENT_COLOURS).
_TAB10 = (
    '#1f77b4',
    '#ff7f0e',
    '#2ca02c',
    '#d62728',
    '#9467bd',
    '#8c564b',
    '#e377c2',
    '#7f7f7f',
    '#bcbd22',
    '#17becf',
)
_FOUND_TRUE, _FOUND_FALSE = '#00ff00', '#ffa500'
#: Opacity of the trails: below 1, so that no trail pixel has exactly an agent's colour.
TRAIL_ALPHA = 0.6


# ---- argument checks (the verb's argparse types call these) -------------------------------
def check_out(out) -> pathlib.Path:
    path = pathlib.Path(out)
    if path.suffix.lower() not in FORMATS:
        raise ValueError(
            f'--out: the extension must be one of {", ".join(FORMATS)}, got {path.name!r}'
        )
    return path


def check_fps(fps) -> int:
    lo, hi = FPS_RANGE
    try:
        value = int(fps)
    except (TypeError, ValueError):
        raise ValueError(f'--fps: must be an integer in [{lo}, {hi}], got {fps!r}') from None
    if isinstance(fps, float) and fps != value or not lo <= value <= hi:
        shown = fps if isinstance(fps, float) else value
        raise ValueError(f'--fps: must be an integer in [{lo}, {hi}], got {shown}')
    return value


def check_size(size) -> tuple[int, int]:
    """``'WxH'`` or ``(W, H)`` [px], each even and in :data:`SIZE_RANGE`."""
    lo, hi = SIZE_RANGE
    why = f'--size: must be WxH, two even integers in [{lo}, {hi}], got {size!r}'
    try:
        w, h = (int(v) for v in (size.lower().split('x') if isinstance(size, str) else size))
    except (TypeError, ValueError):
        raise ValueError(why) from None
    if not all(lo <= v <= hi and v % 2 == 0 for v in (w, h)):
        raise ValueError(why)
    return w, h


def find_bag(path) -> pathlib.Path:
    """The rosbag2 folder ``path`` (with its metadata.yaml), or the ``bag/`` of a run folder."""
    path = pathlib.Path(path)
    for candidate in (path, path / 'bag'):
        if (candidate / 'metadata.yaml').is_file():
            return candidate
    raise ValueError(
        f'BAG: {path} is not a rosbag2 folder (no metadata.yaml) nor a run folder with a bag/'
    )


def bag_topics(bag: pathlib.Path) -> set:
    """The topics recorded in ``bag``."""
    from rosbags.highlevel import AnyReader

    with AnyReader([pathlib.Path(bag)]) as reader:
        return {c.topic for c in reader.connections}


def require(bag: pathlib.Path, present: set, needed, what: str) -> None:
    """A ValueError naming the first topic of ``needed`` that ``bag`` lacks."""
    for need in needed:
        if need not in present:
            raise ValueError(
                f'BAG: {bag} has no {need} topic; render draws {what} from its {", ".join(needed)}'
            )


def mission_beside(bag: pathlib.Path, why: str):
    """The mission a bag recorded, for what no other message of it carries (``why``): the
    simulator's latched ``/mission/config`` (the mission's YAML) when the bag has it, else the
    ``config.yaml`` that ``coopsearch launch`` writes beside ``bag/`` (bags recorded before
    the topic existed).  Raises ValueError naming what is missing or not a mission."""
    import yaml

    from coopsearch_agent.core.mission.schema import MissionError, parse_mission
    from coopsearch_agent.mission_io import load_mission
    from coopsearch_tools.results import read_topics

    bag = pathlib.Path(bag)
    recorded = read_topics(bag, [topics.MISSION_CONFIG]).get(topics.MISSION_CONFIG, [])
    if recorded:
        text = recorded[-1][1].data
        try:
            return parse_mission(yaml.safe_load(text))
        except (MissionError, yaml.YAMLError) as exc:
            raise ValueError(f'BAG: its {topics.MISSION_CONFIG} is not a mission: {exc}') from None
    path = bag.parent / 'config.yaml'
    if not path.is_file():
        raise ValueError(
            f'BAG: {bag} holds no {why} and no {topics.MISSION_CONFIG}; render then reads the '
            f'config.yaml that `coopsearch launch` writes beside the bag, and there is no {path}'
        )
    try:
        return load_mission(path)
    except MissionError as exc:
        raise ValueError(f'BAG: {path} beside the bag is not a mission: {exc}') from None


# ---- the mission as the bag tells it --------------------------------------------------------
@dataclass(frozen=True)
class Recording:
    """What a chapter 2-3 frame needs, read from a bag.  Positions [m] in frame ``map``."""

    steps: tuple  # (S,) steps 0 .. final
    agent_ids: tuple  # every agent seen in the statuses, ascending
    xy: np.ndarray  # (S, n_agents, 2) positions; NaN where the agent was not live
    found_true: tuple  # (S,) the simulator's counts
    found_false: tuple
    n_targets: int
    outcome: str  # the final status' state (RUNNING for a bag without a final one)
    grid_steps: tuple  # (G,) steps of the maps below, ascending
    grids: tuple  # (G,) (H, W) log_map of map_agent's maps
    resolution_m: float
    width: int
    height: int
    truth_xy: np.ndarray  # (K, 2) true targets
    found: tuple  # ((step, x_m, y_m, true?), ...) declarations, in step order
    regions: tuple  # ((x0, y0, x1, y1), ...) uncertainty regions [m]
    map_agent: int
    map_label: str  # what the map shows ('P(target)' or 'uncertainty')


def _records(status) -> list:
    """The first well-formed status of each step, from step 0 up to the first final one (a
    later final status of a step replaces a running one: the chapter 4 simulator's rule) or,
    in a bag that ends early, up to the last step without a gap.

    :func:`coopsearch_tools.results.step_records` is the rule for results; it needs the mission
    to judge a status, which a bag alone does not have."""
    final_states = FINAL_STATES
    by_step = {}
    for _, msg in status:
        try:
            rec = status_from_msg(msg)
        except ConversionError:
            continue
        old = by_step.get(rec.step)
        if old is None or (rec.state in final_states and old.state not in final_states):
            by_step[rec.step] = rec
    out = []
    for k in range(len(by_step)):
        if k not in by_step:
            break
        out.append(by_step[k])
        if by_step[k].state in final_states:
            break
    return out


def outcome(status) -> str:
    """The name of the last state among ``/mission/status`` messages ``[(t_ns, msg), ...]``
    (:func:`_records`' rule), RUNNING when there is none."""
    records = _records(status)
    return records[-1].state.name if records else 'RUNNING'


def log_map(layers: np.ndarray, names: list) -> np.ndarray:
    """What a frame shows of an agent's maps, ``(H, W)``: ``log10`` of the probability of a
    target (its layers summed, the virtual target's too) or, in a mission that reduces
    uncertainty, of the uncertainty map, clipped to ``[LOG_FLOOR, 0]``.

    A log scale because the maps change by factors: a look multiplies a cell's probability
    (a miss) or its uncertainty (by mu, Dempster's rule); on a linear scale the few cells with
    detections would take the whole colour range and the searched terrain would not show."""
    keep = [k for k, n in enumerate(names) if n == 'uncertainty'] or list(range(len(names)))
    value = np.asarray(layers, dtype=float)[keep].sum(axis=0)
    with np.errstate(divide='ignore'):
        return np.clip(np.log10(value), LOG_FLOOR, 0.0)


def chapter_module(present: set):
    """The module that draws the bag whose topics are ``present`` (None: chapters 2-3)."""
    for topic, module, _ in CHAPTERS:
        if topic in present:
            return importlib.import_module(f'coopsearch_tools.{module}')
    return None


def read_recording(bag, map_agent: int = 1):
    """The mission of ``bag`` (a rosbag2 folder or a run folder) for :func:`frames`: a
    :class:`Recording` for chapters 2-3, the chapter's own recording for chapters 4-6.

    Raises ValueError naming what is missing (a topic, the config.yaml of chapters 5-6)."""
    bag = find_bag(bag)
    present = bag_topics(bag)
    module = chapter_module(present)
    if module is not None:
        return module.read(bag, present, map_agent)
    return read_search(bag, present, map_agent, SEARCH)


def read_search(bag: pathlib.Path, present: set, map_agent: int, what: str) -> Recording:
    """The search team's :class:`Recording` (chapters 2-3, and the search of chapter 4):
    ``/mission/status`` from step 0 and agent ``map_agent``'s ``belief`` are needed."""
    from coopsearch_tools.results import accepted_found, read_topics

    ns = topics.agent_ns(map_agent)
    belief_topic, marker_topic = f'{ns}/{topics.BELIEF}', f'{ns}/{topics.MARKERS}'
    require(bag, present, (topics.STATUS, belief_topic), what)
    action_topics = {
        int(t.split('/')[1].removeprefix('agent_')): t
        for t in present
        if t.startswith('/agent_') and t.endswith(f'/{topics.ACTION}')
    }
    got = read_topics(
        bag, [topics.STATUS, topics.TARGETS, belief_topic, marker_topic, *action_topics.values()]
    )
    records = _records(got[topics.STATUS])
    if not records:
        raise ValueError(f'BAG: {bag} has no {topics.STATUS} of step 0 to start from')
    ids = tuple(sorted({i for r in records for i in r.agent_ids}))
    xy = np.full((len(records), len(ids), 2), np.nan)
    for k, r in enumerate(records):
        for i, x, y in zip(r.agent_ids, r.x_m, r.y_m):
            xy[k, ids.index(i)] = (x, y)

    grids = {}
    info = None
    for _, msg in got[belief_topic]:
        try:
            layers = belief_layers(msg)
        except ValueError:  # data of another size than its layers x height x width
            continue
        info = (float(msg.resolution), int(msg.width), int(msg.height))
        names = list(msg.layer_names)
        grids[int(msg.step)] = log_map(layers, names)
        label = 'uncertainty' if 'uncertainty' in names else 'P(target)'
    if info is None:
        raise ValueError(f'BAG: {bag} has no {belief_topic} map to draw')
    res, w, h = info

    truth = got[topics.TARGETS]
    truth_xy = np.array(
        [(p.position.x, p.position.y) for p in truth[-1][1].poses] if truth else [], dtype=float
    ).reshape(-1, 2)
    truth_cells = set(targets_from_msg(truth[-1][1], w, res)) if truth else set()
    declared = accepted_found(records, {i: got[t] for i, t in action_topics.items()})
    found, seen = [], set()
    for f in declared:
        key = (f.target_id, f.cell if f.target_id == 0 else -1)
        if key in seen:  # a teammate's later declaration of the same target
            continue
        seen.add(key)
        row, col = divmod(int(f.cell), w)
        found.append((int(f.step), (col + 0.5) * res, (row + 0.5) * res, f.cell in truth_cells))

    regions = ()
    if got[marker_topic]:
        for mk in got[marker_topic][-1][1].markers:
            # markers.NS_REGIONS: a LINE_LIST of 4 segments (8 points) per region
            if mk.ns == 'regions' and len(mk.points) % 8 == 0:
                pts = [(p.x, p.y) for p in mk.points]
                regions = tuple(
                    (
                        min(x for x, _ in pts[j : j + 8]),
                        min(y for _, y in pts[j : j + 8]),
                        max(x for x, _ in pts[j : j + 8]),
                        max(y for _, y in pts[j : j + 8]),
                    )
                    for j in range(0, len(pts), 8)
                )
    return Recording(
        steps=tuple(r.step for r in records),
        agent_ids=ids,
        xy=xy,
        found_true=tuple(r.found_true for r in records),
        found_false=tuple(r.found_false for r in records),
        n_targets=records[0].n_targets,
        outcome=records[-1].state.name,
        grid_steps=tuple(sorted(grids)),
        grids=tuple(grids[k] for k in sorted(grids)),
        resolution_m=res,
        width=w,
        height=h,
        truth_xy=truth_xy,
        found=tuple(found),
        regions=regions,
        map_agent=map_agent,
        map_label=label,
    )


# ---- drawing helpers (every chapter's frames use these) ------------------------------------
def agent_colour(agent_id: int) -> str:
    """The colour agent ``agent_id`` is drawn in (``#rrggbb``)."""
    return _TAB10[(agent_id - 1) % len(_TAB10)]


def agent_rgb(agent_id: int) -> np.ndarray:
    """:func:`agent_colour` as ``(3,)`` uint8, the value of the marker's inner pixels."""
    c = agent_colour(agent_id)
    return np.array([int(c[k : k + 2], 16) for k in (1, 3, 5)], dtype=np.uint8)


def figure(size):
    """``(fig, canvas)``: a black Figure of ``size`` [px] on its own Agg canvas (no pyplot
    state, no GUI backend)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w_px, h_px = check_size(size)
    fig = Figure(figsize=(w_px / DPI, h_px / DPI), dpi=DPI, facecolor='black')
    return fig, FigureCanvasAgg(fig)


def map_axes(fig, x_max: float, y_max: float, x_min: float = 0.0, y_min: float = 0.0):
    """The map's axes (the left 78 % of the frame after its tick labels; the right strip is
    for a colour bar or labels)."""
    ax = fig.add_axes((0.08, 0.05, 0.78, 0.87), facecolor='black')
    ax.set_xlim(x_min, x_max)
    ax.set_ylim(y_min, y_max)
    ax.set_aspect('equal')
    ax.tick_params(colors='0.7', labelsize=8)
    return ax


def colour_bar(fig, image, label: str):
    """A colour bar for ``image`` in the frame's right strip."""
    bar = fig.colorbar(image, cax=fig.add_axes((0.89, 0.05, 0.025, 0.87)))
    bar.set_label(label, color='0.85')
    bar.ax.tick_params(colors='0.7', labelsize=8)
    return bar


def title(ax):
    return ax.set_title('', color='white', fontsize=11)


def grab(canvas) -> np.ndarray:
    """The canvas as an ``(H, W, 3) uint8`` RGB array (drawn now)."""
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


class Team:
    """Each agent's trail (translucent) and marker (solid, edge-less: its inner pixels are
    exactly :func:`agent_colour`), updated by :meth:`show`."""

    def __init__(self, ax, agent_ids, marker: str = 'o', size: float = 11, zorder: int = 5):
        self.trails, self.marks = [], []
        for i in agent_ids:
            c = agent_colour(i)
            self.trails.append(
                ax.plot([], [], '-', color=c, lw=1.5, alpha=TRAIL_ALPHA, zorder=zorder)[0]
            )
            # not clipped: an agent on the boundary is drawn whole, where it is
            mark = ax.plot([], [], marker, ms=size, mfc=c, mew=0, zorder=zorder + 1)[0]
            mark.set_clip_on(False)
            self.marks.append(mark)

    def show(self, xy: np.ndarray, k: int) -> None:
        """Trails up to frame ``k`` and markers at frame ``k`` of ``xy`` ``(S, n, 2)`` (NaN
        where an agent is not live: nothing drawn)."""
        for a, (trail, mark) in enumerate(zip(self.trails, self.marks)):
            path = xy[: k + 1, a]
            trail.set_data(path[:, 0], path[:, 1])
            mark.set_data([xy[k, a, 0]], [xy[k, a, 1]])


class FoundRings:
    """Rings on the found declarations: green where a true target is, orange where none is."""

    def __init__(self, ax, size: float = 16):
        ring = dict(ls='none', marker='o', ms=size, mfc='none', mew=2.5, zorder=4)
        self.lines = {
            True: ax.plot([], [], mec=_FOUND_TRUE, **ring)[0],
            False: ax.plot([], [], mec=_FOUND_FALSE, **ring)[0],
        }

    def show(self, found, step: int) -> None:
        """``found``: ``((step, x, y, true?), ...)``; those of steps <= ``step`` are drawn."""
        for truly, line in self.lines.items():
            pts = [(x, y) for s, x, y, ok in found if s <= step and ok == truly]
            line.set_data([p[0] for p in pts], [p[1] for p in pts])


def stars(ax, xy) -> None:
    """The true targets (white stars) at ``xy`` ``(K, 2)``."""
    if len(xy):
        ax.plot(*np.asarray(xy).T, '*', ms=14, mfc='white', mec='black', zorder=3)


def search_background(fig, ax, rec: Recording):
    """The search team's map image (with its colour bar), regions and true targets; returns
    the image, for :func:`show_map`."""
    from matplotlib.patches import Rectangle

    res, w, h = rec.resolution_m, rec.width, rec.height
    image = ax.imshow(
        rec.grids[0],
        origin='lower',
        extent=(0, w * res, 0, h * res),
        cmap='bone',
        vmin=LOG_FLOOR,
        vmax=0.0,
        interpolation='nearest',
    )
    colour_bar(fig, image, f'log10 {rec.map_label}')
    for x0, y0, x1, y1 in rec.regions:
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec='0.85', ls='--', lw=1))
    stars(ax, rec.truth_xy)
    return image


def show_map(image, rec: Recording, step: int) -> None:
    """The latest map published at or before ``step`` (before the first: the first)."""
    g = np.searchsorted(rec.grid_steps, step, side='right') - 1
    image.set_data(rec.grids[max(g, 0)])


def frames(rec, size=DEFAULT_SIZE) -> Iterator[np.ndarray]:
    """The frames of ``rec`` (any chapter's :func:`read_recording`), one per step:
    ``(H, W, 3) uint8`` RGB arrays of ``size`` [px]."""
    if isinstance(rec, Recording):
        return _search_frames(rec, size)
    return importlib.import_module(type(rec).__module__).frames(rec, size)


def _search_frames(rec: Recording, size) -> Iterator[np.ndarray]:
    fig, canvas = figure(size)
    ax = map_axes(fig, rec.width * rec.resolution_m, rec.height * rec.resolution_m)
    image = search_background(fig, ax, rec)
    rings, team, text = FoundRings(ax), Team(ax, rec.agent_ids), title(ax)
    last = rec.steps[-1]
    for k, step in enumerate(rec.steps):
        show_map(image, rec, step)
        team.show(rec.xy, k)
        rings.show(rec.found, step)
        state = f'  [{rec.outcome}]' if step == last else ''
        text.set_text(
            f'step {step}/{last}  found {rec.found_true[k]}/{rec.n_targets} '
            f'(+{rec.found_false[k]} false)  map: agent {rec.map_agent}{state}'
        )
        yield grab(canvas)


# ---- writers ------------------------------------------------------------------------------
def _write_gif(path: pathlib.Path, images, fps: int) -> None:
    from PIL import Image

    pil = (Image.fromarray(a) for a in images)
    first = next(pil)
    # every frame differs from the last (the title holds the step), so Pillow merges none
    first.save(path, save_all=True, append_images=pil, duration=round(1000 / fps), loop=0)


def _ffmpeg():
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ValueError(
            '--out: an .mp4 needs the imageio-ffmpeg package (pip install imageio-ffmpeg), '
            'which is not installed; --out mission.gif works without it'
        ) from None
    return imageio_ffmpeg


def _write_mp4(path: pathlib.Path, images, fps: int, size) -> None:
    ffmpeg = _ffmpeg()
    writer = ffmpeg.write_frames(
        str(path),
        size,
        fps=fps,
        codec='libx264',
        pix_fmt_in='rgb24',
        pix_fmt_out='yuv420p',
        macro_block_size=2,
    )
    writer.send(None)
    try:
        for a in images:
            writer.send(np.ascontiguousarray(a))
    finally:
        writer.close()


def render(
    bag,
    out,
    fps: int = DEFAULT_FPS,
    size=DEFAULT_SIZE,
    frame_png=None,
    frame_step: int | None = None,
    map_agent: int = 1,
    progress: bool = True,
) -> int:
    """Write the animation of ``bag`` to ``out`` (``.gif``, or ``.mp4`` with imageio-ffmpeg)
    and, if ``frame_png`` is given, the frame of ``frame_step`` (default: the last) as a PNG.

    Returns the number of frames (the mission's steps + 1; in chapter 4 its metrics records,
    :mod:`coopsearch_tools.render_coverage`).  Raises ValueError naming the
    argument for a bad one, or what the bag lacks (a topic, or chapter 5-6's config.yaml)."""
    out, fps, size = check_out(out), check_fps(fps), check_size(size)
    if out.suffix.lower() == '.mp4':
        _ffmpeg()  # before the bag is read: say at once that it cannot be written
    rec = read_recording(bag, map_agent)
    if frame_step is not None and frame_step not in rec.steps:
        raise ValueError(
            f'--frame-step: must be a step of the mission, in [0, {rec.steps[-1]}], '
            f'got {frame_step}'
        )
    want = rec.steps[-1] if frame_step is None else frame_step
    from tqdm import tqdm

    def shown():
        with tqdm(
            total=len(rec.steps),
            desc='render',
            unit='frame',
            disable=not progress,
            file=sys.stderr,
        ) as bar:
            for step, image in zip(rec.steps, frames(rec, size)):
                if frame_png is not None and step == want:
                    from PIL import Image

                    pathlib.Path(frame_png).parent.mkdir(parents=True, exist_ok=True)
                    Image.fromarray(image).save(frame_png)
                bar.update(1)
                yield image

    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == '.gif':
        _write_gif(out, shown(), fps)
    else:
        _write_mp4(out, shown(), fps, size)
    return len(rec.steps)
