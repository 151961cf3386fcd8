"""Regenerate the pictures in README.md and docs/ from the project's own commands.

    python scripts/readme_images.py            # runs `cocarry demo` into runs/readme-demo first
    python scripts/readme_images.py --run DIR  # reuse an existing demo run folder

Writes docs/images/demo_scene.png (a frame of the demo's animation), docs/images/mjt4.png
(`cocarry trajectory mjt4` + `cocarry plot`), when the thesis recordings are present in
../shared, docs/images/physical_traj_1_50hz.png and, with --rerun-screenshot, a screenshot of the
Rerun viewer on the demo's recording (`cocarry view`), docs/images/rerun_viewer.png. Without a
display that needs a virtual one and a software Vulkan driver (Debian: `apt-get install xvfb
mesa-vulkan-drivers`): the viewer is run as ``xvfb-run rerun --screenshot-to`` with lavapipe.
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
    ap.add_argument("--rerun-screenshot", action="store_true",
                    help="also a screenshot of the Rerun viewer (needs cocarry[view])")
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
    if args.rerun_screenshot:
        _rerun_screenshot(run)
    return 0


def _rerun_screenshot(run: Path) -> None:
    import os
    import shutil
    import subprocess

    from PIL import Image

    from cocarry.cli import main as cocarry

    rrd = run / "recording.rrd"
    cocarry(["view", str(run), "--no-spawn", "--out", str(rrd)])
    cmd = ["rerun", "--screenshot-to", str(IMAGES / "rerun_viewer.png"), "--window-size",
           "1400x800", str(rrd)]
    env = dict(os.environ)
    if not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")):
        if shutil.which("xvfb-run") is None:
            print("no display and no xvfb-run: rerun_viewer.png not updated")
            return
        cmd = ["xvfb-run", "-a", "-s", "-screen 0 1600x900x24", *cmd]
        lvp = Path("/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")
        if lvp.exists():
            env.update(VK_ICD_FILENAMES=str(lvp), WGPU_BACKEND="vulkan")
    subprocess.run(cmd, env=env, check=True, timeout=300, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    img = Image.open(IMAGES / "rerun_viewer.png")
    img.convert("RGB").resize((img.width // 2, img.height // 2), Image.LANCZOS).save(
        IMAGES / "rerun_viewer.png", optimize=True)
    print(f"wrote {IMAGES / 'rerun_viewer.png'}")


if __name__ == "__main__":
    raise SystemExit(main())
