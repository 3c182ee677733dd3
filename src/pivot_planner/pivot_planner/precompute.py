# Copyright 2026 pivot_feeder_ws maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
``pivot-plan precompute DIR -j N``: fill the result store for a whole parts library.

Every part type of DIR is prepared as the planner node prepares it (its stable poses, Gauss
map and capture regions, symmetry and pose classes, pad choice, capturing grasps, the matrix
at its friction, the feedability report), by a pool of N processes, each with its own
PartsLibrary on the one store file (result_store: WAL, so they write side by side). A
planner started afterwards with the same settings on that file answers from it.

Progress goes to stderr (a bar redrawn in place on a terminal, a line per part otherwise), the
summary to stdout. Exit codes: 0 every part prepared, 1 some part failed (each is named with
its reason), 2 bad arguments (DIR not a parts library, a store that cannot be used, ...).
"""

from concurrent.futures import ProcessPoolExecutor, as_completed
import json
import multiprocessing
import os
import sys
import time

from .core import DEFAULT_TRANSIENT_DEPTH, InvalidArgumentError, PivotPlannerError
from .core.gripper import default_gripper_file, read_gripper
from .core.part_library import check_library_dir
from .planning_service import PartsLibrary, PlannerSettings
from .result_store import ResultStore, default_store_path

__all__ = ['add_parser', 'run', 'settings_of', 'prepare_part']

BAR_WIDTH = 30


def add_parser(commands):
    sub = commands.add_parser('precompute', help='fill the result store for a parts library')
    sub.add_argument('parts_dir', metavar='DIR', help='parts library directory (part YAMLs)')
    sub.add_argument('-j', '--jobs', type=int, default=1,
                     help='processes computing at once (default 1)')
    sub.add_argument('--store', default=default_store_path(),
                     help=f'the result store file (default {default_store_path()})')
    sub.add_argument('--gripper', metavar='FILE',
                     help="gripper description YAML (default: the cell's, as the planner node "
                          "reads it); 'none': the paper's ideal point fingers")
    sub.add_argument('--pads', help="mount these pads for every part (the planner's pads "
                                    "parameter; default: per part type)")
    sub.add_argument('--transient-depth', type=float, default=DEFAULT_TRANSIENT_DEPTH,
                     help='the planner\'s transient_depth (default '
                          f'{DEFAULT_TRANSIENT_DEPTH:g})')
    sub.add_argument('--json', metavar='FILE', help='write the summary as JSON')
    return sub


def settings_of(args) -> PlannerSettings:
    """
    Return the planner settings of the run: the node's defaults, with the options given.

    The store's keys then match a node started with the same parameters.
    """
    if args.jobs < 1:
        raise InvalidArgumentError(f'-j must be at least 1, got {args.jobs}')
    if not args.store:
        raise InvalidArgumentError('--store must name a file')
    check_library_dir(args.parts_dir)
    path = args.gripper if args.gripper is not None else default_gripper_file()
    gripper = None if path == 'none' else read_gripper(path)
    if args.pads is not None:
        if gripper is None:
            raise InvalidArgumentError('--pads needs a gripper (not --gripper none)')
        gripper.pad(args.pads)
    return PlannerSettings(parts_dir=os.path.abspath(args.parts_dir), gripper=gripper,
                           pads=args.pads, transient_depth=args.transient_depth,
                           result_store=os.path.abspath(os.path.expanduser(args.store)),
                           request_timeout=None)


_library = None   # the worker process's library (one per process, over the shared store)


def _start_worker(settings):
    global _library
    _library = PartsLibrary(settings)


def prepare_part(part_id: str, library: PartsLibrary = None):
    """Prepare one part; return (part_id, 'computed' | 'store' | 'failed', seconds, reason)."""
    library = library or _library
    store = library.store
    misses = store.misses
    started = time.perf_counter()
    try:
        with library.computations.unbounded():
            library.warm_up(part_id)
            library.pad_choice(part_id)
            library.feedability(part_id)
    except PivotPlannerError as error:
        return part_id, 'failed', time.perf_counter() - started, str(error)
    except Exception as error:  # one part's surprise is its failure, not the run's
        return part_id, 'failed', time.perf_counter() - started, \
            f'{type(error).__name__}: {error}'
    outcome = 'computed' if store.misses > misses else 'store'
    return part_id, outcome, time.perf_counter() - started, ''


class _Progress:
    """A text progress bar on stderr: redrawn in place on a terminal, else a line a part."""

    def __init__(self, total, stream=None):
        self.total, self.done = total, 0
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.began = time.monotonic()

    def step(self, part_id, outcome, seconds):
        self.done += 1
        filled = BAR_WIDTH * self.done // max(1, self.total)
        text = (f'precompute [{"#" * filled}{"." * (BAR_WIDTH - filled)}] '
                f'{self.done}/{self.total} {time.monotonic() - self.began:.0f} s  '
                f'{part_id}: {outcome} ({seconds:.1f} s)')
        if self.tty:
            self.stream.write('\r' + text[:119].ljust(119))
            if self.done == self.total:
                self.stream.write('\n')
        else:
            self.stream.write(text + '\n')
        self.stream.flush()


def run(args) -> int:
    began = time.perf_counter()
    settings = settings_of(args)
    # Opened here first: a foreign database is refused before any work, a corrupt one is
    # moved aside once (not by every worker), and a read-only place is named.
    store = ResultStore(settings.result_store,
                        warn=lambda m: print(f'pivot-plan: warning: {m}', file=sys.stderr))
    if store.in_memory:
        store.close()
        raise InvalidArgumentError(f'--store {args.store!r} cannot be written: a precompute '
                                   f'in memory would be lost')
    library = PartsLibrary(settings, store=store)
    ids = library.part_ids()
    progress = _Progress(len(ids))
    results = []
    if args.jobs == 1 or len(ids) == 1:
        for part_id in ids:
            results.append(prepare_part(part_id, library))
            progress.step(*results[-1][:3])
    else:
        context = multiprocessing.get_context('forkserver')
        with ProcessPoolExecutor(max_workers=min(args.jobs, len(ids)), mp_context=context,
                                 initializer=_start_worker, initargs=(settings,)) as pool:
            futures = {pool.submit(prepare_part, part_id): part_id for part_id in ids}
            for future in as_completed(futures):
                try:
                    result = future.result()
                except Exception as error:  # a worker died (out of memory, a signal)
                    result = (futures[future], 'failed', 0.0,
                              f'the worker process failed: {type(error).__name__}: {error}')
                results.append(result)
                progress.step(*result[:3])
    seconds = time.perf_counter() - began
    counts = {kind: sum(r[1] == kind for r in results) for kind in ('computed', 'store',
                                                                    'failed')}
    print(f'precompute {settings.parts_dir}: {len(ids)} parts: {counts["computed"]} computed, '
          f'{counts["store"]} from the store, {counts["failed"]} failed; {seconds:.1f} s with '
          f'-j {args.jobs}; store {store.path}: {store.count()} results, '
          f'{store.size_bytes() / 1e6:.2f} MB')
    for part_id, outcome, _, reason in sorted(results):
        if outcome == 'failed':
            print(f'  failed: {part_id}: {reason}')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump({'schema': 'pivot_planner/precompute/1', 'parts_dir': settings.parts_dir,
                       'store': store.path, 'jobs': args.jobs, 'seconds': seconds,
                       'parts': len(ids), **counts, 'results': store.count(),
                       'store_bytes': store.size_bytes(),
                       'per_part': [{'part': p, 'outcome': o, 'seconds': s, 'reason': r}
                                    for p, o, s, r in sorted(results)]}, stream, indent=1)
    store.close()
    return 1 if counts['failed'] else 0
