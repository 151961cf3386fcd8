"""Regenerate the pictures in README.md and docs/ from the project's own commands.

    python scripts/readme_images.py            # runs `cocarry demo` into runs/readme-demo first
    python scripts/readme_images.py --run DIR  # reuse an existing demo run folder

Writes docs/images/demo_scene.png (a frame of the demo's animation), docs/images/mjt4.png
(`cocarry trajectory mjt4` + `cocarry plot`) and, when the thesis recordings are present in
../shared, docs/images/physical_traj_1_50hz.png.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
IMAGES = REPO / "docs" / "images"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", help="existing `cocarry demo` run folder (default: run the demo)")
    ap.add_argument("--frame", type=float, default=0.5,
                    help="which part of the animation to show, 0..1 (default 0.5)")
    args = ap.parse_args()

    import imageio.v3 as iio

    from cocarry.cli import main as cocarry

    IMAGES.mkdir(parents=True, exist_ok=True)
    run = Path(args.run) if args.run else REPO / "runs" / "readme-demo"
    if not args.run:
        if cocarry(["demo", "--out", str(run)]) != 0:
            return 1
    gif = run / "animation.gif"
    if gif.exists():
        frames = iio.imread(gif, index=None)
        k = min(len(frames) - 1, max(0, int(args.frame * (len(frames) - 1))))
        iio.imwrite(IMAGES / "demo_scene.png", frames[k])
        print(f"wrote {IMAGES / 'demo_scene.png'} (frame {k} of {len(frames)})")
    else:
        print(f"{gif} not found (no offscreen renderer?): demo_scene.png not updated")
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "mjt4.csv"
        cocarry(["trajectory", "mjt4", "--out", str(csv)])
        cocarry(["plot", str(csv), "--out", str(IMAGES / "mjt4.png"), "--title",
                 "mjt4: minimum-jerk trajectory through a via-point (thesis Table 3.1), "
                 "F = 1 kg · a"])
    rec = REPO.parent / "shared" / "data" / "thesis" / "physical_traj_1.csv"
    if rec.exists():
        cocarry(["plot", str(rec), "--format", "thesis", "--rate", "50", "--out",
                 str(IMAGES / "physical_traj_1_50hz.png"), "--title",
                 "thesis recording 1 at the estimated 50 Hz, force rotated into the base frame"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
