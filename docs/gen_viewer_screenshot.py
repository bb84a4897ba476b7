"""Screenshot of the live viewer (``python -m mrenvs.apps.play``) for the docs: docs/img/viewer.png.

    python docs/gen_viewer_screenshot.py [--task target_enclosing] [--seconds 6] [--out PNG]

Without a display it starts itself again under a virtual one (``xvfb-run``, from the
``xvfb`` package) and opens the real window (TkAgg): the viewer runs in real time for
``--seconds``, a push (``p``) is sent half-way, and the window's figure, with the keys
legend and the achieved speed, is saved. ``--agg`` draws the same figure on the Agg
canvas instead (no window; the speed reads ``--``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="target_enclosing")
    p.add_argument("--seconds", type=float, default=6.0)
    p.add_argument("--out", default=str(ROOT / "docs" / "img" / "viewer.png"))
    p.add_argument("--agg", action="store_true", help="no window: draw the figure on Agg")
    args = p.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    if not args.agg and not os.environ.get("DISPLAY"):
        xvfb = shutil.which("xvfb-run")
        if xvfb is None:
            print("no display and no xvfb-run: drawing on Agg (apt-get install xvfb for the window)")
            args.agg = True
        else:
            cmd = [xvfb, "-a", "-s", "-screen 0 1280x900x24", sys.executable, __file__,
                   "--task", args.task, "--seconds", str(args.seconds), "--out", args.out]
            return subprocess.run(cmd, cwd=ROOT).returncode

    from mrenvs.apps import play

    viewer = play.Viewer(args.task, policy="expert")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    if args.agg:
        play.run_headless(viewer, 40, play.parse_keys("p@20"), None)
        play.screenshot(viewer, args.out)
    else:
        import matplotlib

        matplotlib.use("TkAgg")
        # a push half-way, as a user's key press would do
        play.run_window(viewer, max_seconds=args.seconds, screenshot_path=args.out,
                        scripted_keys={args.seconds / 2: "p"})
    print(f"wrote {args.out}; messages: {viewer.messages}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
