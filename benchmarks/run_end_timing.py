"""
How long a run's processes take to end after the work ends (issue 23), measured.

For each case (mode x layout x fault), one short ``flywheel-pid-circle-coupled`` run through
the real node processes (:func:`flexarm_control.experiments.ros_run.run_through_ros`). The
simulator's ``done:`` line carries its wall time (rcutils' stamp); every process's exit is
watched (``/proc/<pid>/stat`` state: gone or a zombie) every 5 ms from the moment the
recorder is ready. Reported per case: the last process exit and ``run_through_ros``'s
return, each in seconds after ``done:``, and whether the run raised.

Faults: ``healthy``; ``controller`` (joint2's controller SIGKILLed at sample 2000; isolated
and controllers layouts only); ``recorder`` (the recorder SIGKILLed at sample 2000: the
run must fail naming it).

Usage: ``python benchmarks/run_end_timing.py [--repeat N] [--only MODE/LAYOUT/FAULT ...]
[--json F]``
"""

import argparse
import json
import os
import re
import signal
import statistics
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import add_keep_option, RunFolders  # noqa: E402
from fault_injection import _domain, _kill_when  # noqa: E402

CASES = [(mode, layout, fault)
         for mode in ('lockstep', 'realtime')
         for layout in ('isolated', 'shared')
         for fault in ('healthy', 'controller', 'recorder')
         if not (layout == 'shared' and fault != 'healthy')]
KILL_SAMPLE = 2000
KILLED = {'controller': 'joint2_controller', 'recorder': 'bag_recorder'}


#: Every run's folder; removed as each case ends unless --keep.
FOLDERS = RunFolders()


def _exited(pid):
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] in 'ZX'
    except OSError:
        return True


def _watch(pids, exits, stop):
    while not stop.is_set() and len(exits) < len(pids):
        for name, pid in pids.items():
            if name not in exits and _exited(pid):
                exits[name] = time.time()
        time.sleep(0.005)


def run_case(mode, layout, fault):
    """Run one case; return its timings (s after the simulator's ``done:``)."""
    from flexarm_control.experiments import flywheel
    from flexarm_control.experiments.ros_run import run_through_ros, RunError
    e = flywheel.make_experiment('pid', 'circle', True, settle_time=0.5)
    out = FOLDERS.new(f'end-{mode}-{layout}-{fault}-')
    exits, stop, watcher = {}, threading.Event(), []

    def on_start(pids):
        if fault != 'healthy':
            _kill_when(os.path.join(out, 'logs', 'plant_simulator.log'
                                    if layout == 'isolated' else 'container.log'),
                       f'progress: sample {KILL_SAMPLE}/', pids[KILLED[fault]])
        t = threading.Thread(target=_watch, args=(pids, exits, stop), daemon=True)
        t.start()
        watcher.append(t)
    error = None
    try:
        run_through_ros(e, out, domain_id=_domain(), verbose=False, mode=mode,
                        layout=layout, controller_state=False, on_start=on_start,
                        allow_dead=(KILLED[fault],) if fault == 'controller' else ())
    except RunError as exc:
        error = str(exc).splitlines()[0]
    returned = time.time()
    time.sleep(0.05)
    stop.set()
    for t in watcher:
        t.join()
    text = ''
    for name in os.listdir(os.path.join(out, 'logs')):
        if name.endswith('.log'):
            with open(os.path.join(out, 'logs', name)) as f:
                text += f.read()
    m = re.search(r'\[INFO\] \[([\d.]+)\] \[plant_simulator\]: done:', text)
    done = float(m.group(1)) if m else float('nan')
    return {'mode': mode, 'layout': layout, 'fault': fault,
            'last_exit_after_done_s': max(exits.values()) - done if exits else None,
            'exits_after_done_s': {k: round(v - done, 3) for k, v in exits.items()},
            'returned_after_done_s': returned - done, 'error': error}


def main():
    """Run the cases, print a table, optionally write JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--repeat', type=int, default=1)
    parser.add_argument('--only', nargs='*', default=None)
    parser.add_argument('--json')
    add_keep_option(parser)
    args = parser.parse_args()
    FOLDERS.keep = args.keep
    results = []
    for case in CASES:
        if args.only and '/'.join(case) not in args.only:
            continue
        try:
            runs = [run_case(*case) for _ in range(args.repeat)]
        finally:
            FOLDERS.clean()
        last = [r['last_exit_after_done_s'] for r in runs
                if r['last_exit_after_done_s'] is not None]
        ret = [r['returned_after_done_s'] for r in runs]
        print(f'{"/".join(case):32s} last exit {statistics.median(last):6.3f} s '
              f'(max {max(last):6.3f}), returned {statistics.median(ret):6.3f} s; '
              f'{runs[-1]["error"] or "ok"}; {runs[-1]["exits_after_done_s"]}', flush=True)
        results.append({'case': '/'.join(case), 'runs': runs})
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(results, f, indent=1)


if __name__ == '__main__':
    signal.signal(signal.SIGINT, signal.default_int_handler)
    main()
