"""``./wave eval matrix``: the default graph on a fixed list of simulated seas, one scored row each.

Each row simulates a scene (cached in the work folder by its parameters), replays it through the
default graph (``./wave run``'s lossless replay, no hand-made graph file) and scores it with
``./wave eval waves``: line precision and recall within the rig's range, impacts judged by the
water at the bow at the rig's lead (2 s for the 12 cm rigs, 5 s for the wide rig), and the
confirmed tracks (none may be reported on the calm row). Two fixed lists: ``validation``, whose
seeds are never used for tuning, and ``tuning``, other seeds and conditions to tune on. A row
takes minutes (60 s scenes); the matrix is a benchmark, not a test.

Targets (issue 18), checked per row: 12 cm rigs at 2 s impact precision >= 0.8, recall >= 0.7,
median |error| <= 0.3 s; wide rig at 5 s precision >= 0.7, median |error| <= 0.6 s; line
precision >= 0.9; calm row no confirmed track. Beside them each row prints its ceiling ("ceil P",
"c med"): the precision and median error a perfect tracker of the simulator's crests at constant
speed gets at that lead (waves.impacts.ceiling_predictions), so a row shows how much of its gap is
perception. Its recall is in the JSON but bounds nothing: the truth crests start at 0.3 Hs.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import shutil
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

RIGS = {  # name -> (baseline, baseline length m)
    'h12': ('horizontal', 0.12),
    'v12': ('vertical', 0.12),
    'wide': ('horizontal', 1.1),
}


@dataclass(frozen=True)
class Condition:
    """One simulated sea and rig. Angles in deg; heading: waves come from this far off the bow, + port."""

    name: str
    rig: str  # 'h12' | 'v12' | 'wide'
    camera_height: float  # m, rig centre above mean water
    hs: float  # m
    tp: float  # s
    heading_deg: float
    spreading_deg: float
    speed: float  # m/s, boat speed
    seed: int
    swell_hs: float = 0.0  # m
    swell_tp: float = 10.0  # s
    swell_heading_deg: float = 0.0
    duration: float = 60.0  # s

    @property
    def wide(self) -> bool:
        return self.rig == 'wide'

    @property
    def calm(self) -> bool:
        return self.hs < 0.05 and self.swell_hs == 0

    @property
    def lead_s(self) -> str:
        """The lead time (bin key) the targets are judged at."""
        return '5' if self.wide else '2'

    @property
    def max_range_m(self) -> float:
        """m, the rig's range: lines and crests beyond are not scored."""
        return 50.0 if self.wide else 20.0

    @property
    def min_hit_height_m(self) -> float:
        """m, smallest wave at the bow whose crest is a real hit."""
        return 0.12 if self.wide else 0.06

    def scenario(self, duration: float | None = None):
        from wave_perception.sim.sea import SeaScenario

        baseline, length = RIGS[self.rig]
        return SeaScenario(
            hs=self.hs,
            tp=self.tp,
            heading_deg=self.heading_deg,
            spreading_deg=self.spreading_deg,
            swell_hs=self.swell_hs,
            swell_tp=self.swell_tp,
            swell_heading_deg=self.swell_heading_deg,
            camera_height=self.camera_height,
            baseline=baseline,
            baseline_length=length,
            speed=self.speed,
            duration=duration or self.duration,
            seed=self.seed,
        )


C = Condition
#: never used for tuning: seeds 101-113
VALIDATION = (
    C('h12 0.5 m Hs0.3 Tp3 head', 'h12', 0.5, 0.3, 3.0, 0, 20, 1.0, 101),
    C('v12 0.5 m Hs0.3 Tp3 head', 'v12', 0.5, 0.3, 3.0, 0, 20, 1.0, 102),
    C('h12 0.3 m Hs0.15 Tp2.5 20deg', 'h12', 0.3, 0.15, 2.5, 20, 30, 0.5, 103),
    C('h12 1.0 m Hs0.5 Tp4 30deg 2m/s', 'h12', 1.0, 0.5, 4.0, 30, 15, 2.0, 104),
    C('v12 0.8 m Hs0.4 Tp3.5 45deg', 'v12', 0.8, 0.4, 3.5, 45, 25, 1.5, 105),
    C('h12 0.5 m Hs0.2 Tp3 3m/s', 'h12', 0.5, 0.2, 3.0, 0, 10, 3.0, 106),
    C('h12 0.6 m Hs0.3 Tp3 60deg', 'h12', 0.6, 0.3, 3.0, 60, 20, 1.0, 107),
    C('h12 0.5 m Hs0.2 Tp3 + swell', 'h12', 0.5, 0.2, 3.0, 0, 20, 1.0, 108, 0.3, 7.0, 30),
    C('v12 0.4 m Hs0.1 Tp2.5 spread40', 'v12', 0.4, 0.1, 2.5, 10, 40, 0.0, 109),
    C('wide 2.0 m Hs0.6 Tp5 20deg', 'wide', 2.0, 0.6, 5.0, 20, 20, 1.0, 110),
    C('wide 2.5 m Hs1.0 Tp7 head', 'wide', 2.5, 1.0, 7.0, 0, 40, 0.0, 111),
    C('wide 1.5 m Hs0.4 Tp4 40deg 2m/s', 'wide', 1.5, 0.4, 4.0, 40, 30, 2.0, 112),
    C('h12 0.5 m calm', 'h12', 0.5, 0.02, 2.5, 0, 20, 1.0, 113),
)
#: the scenes to tune on: seeds 201-207, other conditions inside the same envelope
TUNING = (
    C('tune h12 0.5 m Hs0.3 Tp3', 'h12', 0.5, 0.3, 3.0, 10, 10, 1.0, 201),
    C('tune v12 0.6 m Hs0.25 Tp3', 'v12', 0.6, 0.25, 3.0, 0, 20, 1.0, 202),
    C('tune h12 0.8 m Hs0.4 Tp3.5 30deg', 'h12', 0.8, 0.4, 3.5, 30, 25, 1.5, 203),
    C('tune h12 0.4 m Hs0.2 Tp2.5 2.5m/s', 'h12', 0.4, 0.2, 2.5, 0, 15, 2.5, 204),
    C('tune wide 2.0 m Hs0.6 Tp5 head', 'wide', 2.0, 0.6, 5.0, 0, 20, 1.0, 205),
    C('tune wide 1.8 m Hs0.5 Tp4.5 30deg', 'wide', 1.8, 0.5, 4.5, 30, 25, 1.5, 206),
    C('tune h12 0.5 m calm', 'h12', 0.5, 0.02, 2.5, 0, 20, 1.0, 207),
)
SETS = {'validation': VALIDATION, 'tuning': TUNING}


def _key(cond: Condition, duration: float) -> str:
    text = json.dumps({**asdict(cond), 'duration': duration, 'name': ''}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def simulate(cond: Condition, folder: Path, duration: float) -> Path:
    """The scene's bag in folder (rendered once per set of parameters)."""
    from wave_perception.sim.imu import ImuParams
    from wave_perception.sim.sea import SeaSimulation
    from wave_perception.sim.sea_bag import write_sea_bag

    bag = folder / f'sim_{_key(cond, duration)}'
    if (bag / 'metadata.yaml').exists():
        return bag
    if bag.exists():
        shutil.rmtree(bag)  # an interrupted render
    write_sea_bag(SeaSimulation(cond.scenario(duration)), bag, ImuParams(), progress=False)
    return bag


def left_camera_height(cond: Condition) -> float:
    """m, the left (first) camera's optical centre above mean water at rest: what the graph estimates."""
    return float(cond.scenario().rig().centres_base()[0][2])


def score_row(cond: Condition, run_bag: Path, sim_bag: Path) -> dict:
    """One row of the matrix from a graph output and its simulator bag."""
    from wave_perception.waves.eval import EvalParams, evaluate_runs

    params = EvalParams(max_range_m=cond.max_range_m, min_hit_height_m=cond.min_hit_height_m)
    out = evaluate_runs([(str(run_bag), str(sim_bag))], params, by_input=False)
    im = out['impacts'] or {}
    lead = cond.lead_s
    a = (im.get('all') or {}).get(lead, {})
    n = (im.get('next_impact') or {}).get(lead, {})
    c = ((out.get('impacts_ceiling') or {}).get('all') or {}).get(lead, {})
    tr = out['tracks']
    row = {
        'condition': asdict(cond),
        'lead_s': float(lead),
        'line_precision': out['precision'],
        'line_recall': out['recall'],
        'impact_precision': a.get('precision'),
        'impact_recall': a.get('recall'),
        'impact_median_abs_error_s': a.get('median_abs_error_s'),
        'impact_predictions': a.get('n_predictions'),
        'impact_recall_hits': a.get('n_recall_hits'),
        'next_impact_precision': n.get('precision'),
        'next_impact_median_abs_error_s': n.get('median_abs_error_s'),
        **_ceiling_keys(c),
        'confirmed_tracks': tr['n_confirmed_tracks'],
        'confirmed_tracks_never_associated': tr['n_confirmed_tracks_never_associated'],
        'camera_height_true_m': left_camera_height(cond),
        'camera_height_used_m': out['detector_camera_height_m'],
        'eval': out,
    }
    row['targets'] = targets(cond, row)
    return row


def _ceiling_keys(lead_bin: dict) -> dict:
    """The row's ceiling: a perfect crest tracker's impacts at the row's lead (waves.impacts)."""
    return {
        'ceiling_precision': lead_bin.get('precision'),
        'ceiling_recall': lead_bin.get('recall'),
        'ceiling_median_abs_error_s': lead_bin.get('median_abs_error_s'),
    }


def targets(cond: Condition, row: dict) -> dict:
    """Each target of the row: True (met), False, or None (not measurable: no sample)."""

    def at_least(v, x):
        return None if v is None else v >= x

    def at_most(v, x):
        return None if v is None else v <= x

    if cond.calm:
        return {'no_confirmed_track': row['confirmed_tracks'] == 0}
    out = {'line_precision': at_least(row['line_precision'], 0.9)}
    if cond.wide:
        out['impact_precision'] = at_least(row['impact_precision'], 0.7)
        out['impact_median'] = at_most(row['impact_median_abs_error_s'], 0.6)
    else:
        out['impact_precision'] = at_least(row['impact_precision'], 0.8)
        out['impact_recall'] = at_least(row['impact_recall'], 0.7)
        out['impact_median'] = at_most(row['impact_median_abs_error_s'], 0.3)
    return out


def run_row(cond: Condition, work: Path, duration: float, graph_path: Path | None, keep: bool) -> dict:
    from wave_perception.operator.runner import load_graph, run_graph

    t0 = time.monotonic()
    sim_bag = simulate(cond, work, duration)
    t_sim = time.monotonic() - t0
    out = work / f'run_{_key(cond, duration)}'
    for p in (out, out.parent / f'{out.name}_logs'):
        if p.exists():
            shutil.rmtree(p)
    result = run_graph(str(sim_bag), out, graph=load_graph(graph_path), progress=False)
    t_run = time.monotonic() - t0 - t_sim
    row = score_row(cond, out, sim_bag)
    # every frame of the scene through the whole graph, or the row is scored on a part of it
    row['frames'] = {'scene': cond.scenario(duration).n_frames, 'lines': result.counts.get('/waves/lines', 0)}
    row['graph_drained'] = result.drained
    row['seconds'] = {'simulate': t_sim, 'run': t_run, 'score': time.monotonic() - t0 - t_sim - t_run}
    if not keep:
        shutil.rmtree(out, ignore_errors=True)
    return row


class MissingRun(ValueError):
    """A row asked for offline whose graph run was not kept."""


def offline_row(cond: Condition, work: Path, duration: float, overrides: dict) -> dict:
    """A kept row re-scored with the detector and tracker run in-process on its recorded disparity
    (waves.eval.replay_offline, other parameters in overrides: {'wave_lines': {...},
    'wave_tracker': {...}}): impacts and confirmed tracks only, no line scores."""
    from wave_perception.waves.eval import _read, replay_offline, score_ceiling, score_predictions
    from wave_perception.waves.impacts import ImpactScores
    from wave_stereo_msgs.msg import TruthBow, TruthWaveArray

    key = _key(cond, duration)
    run_bag, sim_bag = work / f'run_{key}', work / f'sim_{key}'
    if not (run_bag / 'metadata.yaml').exists():
        raise MissingRun(f'{work}: no kept run of {cond.name!r} (run the matrix with --keep first)')
    out = replay_offline(str(run_bag), str(sim_bag), overrides.get('wave_lines', {}), overrides.get('wave_tracker', {}))
    truth = _read(str(sim_bag), {'/truth/bow': TruthBow, '/truth/waves': TruthWaveArray})
    scores, ceiling = ImpactScores(min_height_m=cond.min_hit_height_m), ImpactScores(min_height_m=cond.min_hit_height_m)
    score_predictions(scores, out['predictions'], out['made_ns'], truth['/truth/bow'])
    score_ceiling(ceiling, truth['/truth/waves'], out['made_ns'], truth['/truth/bow'])
    im = scores.summary()
    a, n = im['all'][cond.lead_s], im['next_impact'][cond.lead_s]
    row = {
        'condition': asdict(cond),
        'offline': overrides,
        'lead_s': float(cond.lead_s),
        'line_precision': None,
        'line_recall': None,
        'impact_precision': a['precision'],
        'impact_recall': a['recall'],
        'impact_median_abs_error_s': a['median_abs_error_s'],
        'impact_predictions': a['n_predictions'],
        'next_impact_precision': n['precision'],
        **_ceiling_keys(ceiling.summary()['all'][cond.lead_s]),
        'confirmed_tracks': len(out['confirmed_ids']),
        'confirmed_tracks_never_associated': None,
        'camera_height_true_m': left_camera_height(cond),
        'camera_height_used_m': None,
        'frames': {'scene': cond.scenario(duration).n_frames, 'lines': len(out['made_ns'])},
        'impacts': im,
    }
    row['targets'] = {k: v for k, v in targets(cond, row).items() if k != 'line_precision'}
    return row


def parse_overrides(items: list[str]) -> dict:
    """NODE.NAME=VALUE (NODE wave_lines or wave_tracker, VALUE as YAML) -> {node: {name: value}}."""
    import yaml

    out: dict = {}
    for item in items:
        name, sep, text = item.partition('=')
        node, dot, param = name.partition('.')
        if not (sep and dot and param) or node not in ('wave_lines', 'wave_tracker'):
            raise ValueError(f'--param: expected wave_lines.NAME=VALUE or wave_tracker.NAME=VALUE, got {item!r}')
        out.setdefault(node, {})[param] = yaml.safe_load(text)
    return out


def _f(x, spec: str = '.2f') -> str:
    return '-' if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def print_rows(rows: list[dict]) -> None:
    print(
        f'{"condition":<34}{"lead":>5}{"line P":>7}{"line R":>7}{"imp P":>7}{"imp R":>7}{"median":>7}'
        f'{"next P":>7}{"ceil P":>7}{"c med":>7}{"conf":>6}{"phant":>6}{"h true":>7}{"h used":>7}  targets'
    )
    for r in rows:
        c = r['condition']
        met = r['targets']
        text = (
            'all met'
            if all(met.values())
            else ', '.join(f'{k} {"?" if v is None else "no"}' for k, v in met.items() if not v)
        )
        phantoms = r['confirmed_tracks_never_associated']
        frames = r.get('frames')
        if frames and frames['lines'] < frames['scene']:
            text += f' (only {frames["lines"]} of {frames["scene"]} frames through the graph)'
        print(
            f'{c["name"]:<34}{r["lead_s"]:>5g}{_f(r["line_precision"]):>7}{_f(r["line_recall"]):>7}'
            f'{_f(r["impact_precision"]):>7}{_f(r["impact_recall"]):>7}{_f(r["impact_median_abs_error_s"]):>7}'
            f'{_f(r["next_impact_precision"]):>7}{_f(r.get("ceiling_precision")):>7}{_f(r.get("ceiling_median_abs_error_s")):>7}'
            f'{r["confirmed_tracks"]:>6}{_f(phantoms, "d"):>6}'
            f'{_f(r["camera_height_true_m"]):>7}{_f(r["camera_height_used_m"]):>7}  {text}'
        )


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog='wave eval matrix', description='The default graph on a fixed list of simulated seas, one row each.'
    )
    parser.add_argument('--set', choices=sorted(SETS), default='validation', help='which list (default validation)')
    parser.add_argument('--rows', help='comma-separated row numbers (1-based) to run (default all)')
    parser.add_argument('--duration', type=float, default=None, help="s per scene (default: each row's, 60 s)")
    parser.add_argument('--work', type=Path, default=Path('out/matrix'), help='scenes and runs (default out/matrix)')
    parser.add_argument('--graph', type=Path, help="another graph YAML (default: the package's graph.yaml)")
    parser.add_argument('--json', type=Path, help='write every row (with its full evaluation) as JSON')
    parser.add_argument('--keep', action='store_true', help='keep the graph output bags')
    parser.add_argument('--list', action='store_true', help='print the conditions and stop')
    parser.add_argument(
        '--offline',
        action='store_true',
        help='re-score the kept runs in WORK: detector and tracker run here on their recorded disparity '
        '(a tuning loop: seconds a row; impacts only)',
    )
    parser.add_argument(
        '--param',
        action='append',
        default=[],
        metavar='NODE.NAME=VALUE',
        help='with --offline: a wave_lines or wave_tracker parameter other than its config file (repeatable)',
    )
    args = parser.parse_args(argv)
    overrides = parse_overrides(args.param)
    if overrides and not args.offline:
        raise ValueError('--param needs --offline (the graph run takes its parameters from --graph)')
    conds = SETS[args.set]
    if args.rows:
        try:
            picked = [int(x) for x in args.rows.split(',')]
        except ValueError:
            raise ValueError(f'--rows: expected numbers like 1,3,5, got {args.rows!r}') from None
        if not all(1 <= k <= len(conds) for k in picked):
            raise ValueError(f'--rows: the {args.set} set has rows 1-{len(conds)}')
        conds = tuple(conds[k - 1] for k in picked)
    if args.list:
        for k, c in enumerate(SETS[args.set], 1):
            print(f'{k:>3} {c.name:<34} seed {c.seed}')
        return 0
    if args.duration is not None and not args.duration > 0:
        raise ValueError(f'--duration must be > 0 s, got {args.duration}')
    if args.offline:
        rows, missing = [], []
        for k, cond in enumerate(conds, 1):
            print(f'wave eval matrix: offline {k}/{len(conds)} {cond.name}', file=sys.stderr)
            try:
                rows.append(offline_row(cond, args.work, args.duration or cond.duration, overrides))
            except MissingRun as e:  # the other rows still count
                print(f'wave eval matrix: skipped: {e}', file=sys.stderr)
                missing.append(cond.name)
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(
                json.dumps({'set': args.set, 'offline': overrides, 'rows': rows}, indent=1, default=float)
            )
        print_rows(rows)
        if missing:
            print(f'wave eval matrix: no kept run of {len(missing)} row(s): {", ".join(missing)}', file=sys.stderr)
        return 1 if missing else 0
    args.work.mkdir(parents=True, exist_ok=True)
    # offline replays on a domain of their own: two matrices (or a live graph) must not hear each other
    from wave_perception.operator.domains import acquire_domain_id

    os.environ['ROS_DOMAIN_ID'] = str(acquire_domain_id())
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rows = []
    for k, cond in enumerate(conds, 1):
        print(f'wave eval matrix: {k}/{len(conds)} {cond.name}', file=sys.stderr)
        rows.append(run_row(cond, args.work, args.duration or cond.duration, args.graph, args.keep))
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps({'set': args.set, 'rows': rows}, indent=1, default=float))
    print_rows(rows)
    return 0
