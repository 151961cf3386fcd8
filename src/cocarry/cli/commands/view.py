"""``cocarry view RUN_DIR``: an existing run folder as a Rerun recording.

Reads the folder's ``signals.npz`` and ``scenario.json`` (written by ``cocarry demo``,
``simulate`` and ``run --out``; without ``scenario.json`` the scene is the bare UR10e) and writes
``RUN_DIR/recording.rrd`` (or ``--out FILE.rrd``): the 3-D scene and every logged signal on one
timeline (docs/system.md, "Rerun recordings"). The viewer is started for it when one can open
(a display and the ``rerun`` program; ``--spawn`` forces it, ``--no-spawn`` never). Open the file
later with ``rerun FILE.rrd``. Needs the optional Rerun SDK: ``pip install 'cocarry[view]'``.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

NAME = "view"
HELP = "convert a run folder to a Rerun recording (.rrd) and open it in the Rerun viewer"
DESCRIPTION = __doc__


def add_arguments(parser):
    parser.add_argument("run_dir", metavar="RUN_DIR", help="run folder (signals.npz, "
                        "scenario.json)")
    parser.add_argument("--out", metavar="FILE.rrd",
                        help="recording file (default: RUN_DIR/recording.rrd)")
    spawn = parser.add_mutually_exclusive_group()
    spawn.add_argument("--spawn", action="store_true", default=None,
                       help="start the Rerun viewer (default: when a display is available)")
    spawn.add_argument("--no-spawn", dest="spawn", action="store_false",
                       help="only write the file")
    parser.add_argument("--scene-every", type=int, default=None, metavar="N",
                        help="log the 3-D scene every N samples (default 10: 50 Hz)")


def _viewer_can_open() -> bool:
    display = sys.platform in ("darwin", "win32") or bool(
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return display and shutil.which("rerun") is not None


def run(args) -> int:
    from ...errors import CocarryError
    from ...system import rerun_log

    rerun_log.require_rerun()
    log, scen = rerun_log.load_run_dir(args.run_dir)
    out = Path(args.out) if args.out else Path(args.run_dir) / "recording.rrd"
    if out.suffix != ".rrd":
        raise CocarryError(f"--out: expected a .rrd file name, got {str(out)!r}")
    every = rerun_log.SCENE_EVERY if args.scene_every is None else args.scene_every
    spawn = _viewer_can_open() if args.spawn is None else args.spawn
    name = (scen or {}).get("name") or Path(args.run_dir).resolve().name
    info = rerun_log.log_run(log, scen, path=out, spawn=spawn, name=str(name), scene_every=every)
    print(f"view: wrote {info['path']} ({info['n_samples']} samples, scene every "
          f"{info['scene_every']}, {len(info['entities'])} entities)"
          + ("; streamed to the Rerun viewer" if spawn else f"; open it with: rerun {out}"))
    return 0
