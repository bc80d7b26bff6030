"""The README's picture: the default cable run's Meshcat replay (its last frame, through
headless Chromium) beside its ASE plot.

    python -m benchmarks.readme_figure [--output docs/images/overview.png]

Runs the README's main command (``--scenario cable --seed 0 --target-offset -0.04 -0.03
0.5``) into a temporary folder with ``--record``, screenshots the replay with Chromium
(``chromium`` on the PATH: Debian's package) once it has played to its end (the contour on
its target), and writes one PNG.
"""

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from diagrams.cli import OneLineErrorParser, description, path_text, writable_file
from diagrams.simulate import main as simulate

CHROMIUM_FLAGS = ("--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--use-gl=angle",
                  "--enable-unsafe-swiftshader", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run",
                  "--window-size=900,600", "--virtual-time-budget=30000")


def screenshot(html: Path, png: Path, chromium: str) -> None:
    """A screenshot of ``html`` after 30 s of the page's (virtual) time: Meshcat loads and
    plays the recording to its last frame, where it stays."""
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run([chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
                        f"--screenshot={png}", html.resolve().as_uri()],
                       capture_output=True, timeout=120, check=False)
    if not png.is_file():
        raise RuntimeError(f"chromium wrote no screenshot of {html}")


def main(argv=None) -> int:
    parser = OneLineErrorParser(prog="python -m benchmarks.readme_figure",
                                description=description(__doc__))
    parser.add_argument("--output", type=path_text, default=Path("docs/images/overview.png"),
                        help="the PNG (default: docs/images/overview.png)")
    parser.add_argument("--check", action="store_true",
                        help="check the output and that Chromium is there, run nothing")
    args = parser.parse_args(argv)
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    try:
        writable_file(args.output, "--output")
        if chromium is None:
            raise ValueError("chromium is not on the PATH (Debian: apt-get install chromium)")
    except ValueError as error:
        parser.error(str(error))
    if args.check:
        print(f"would run the default cable scenario and write {args.output} ({chromium})")
        return 0
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        simulate(["--scenario", "cable", "--seed", "0", "--target-offset", "-0.04", "-0.03",
                  "0.5", "--output", str(out), "--record", str(out / "replay.html"),
                  "--quiet"])
        screenshot(out / "replay.html", out / "replay.png", chromium)
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [3, 2]})
        for ax, name, title in ((axes[0], "replay.png", "Meshcat replay, its last frame: the "
                                 "current contour (yellow) on the target (red)"),
                                (axes[1], "ase.png", "ASE per iteration")):
            ax.imshow(plt.imread(out / name))
            ax.set_title(title, fontsize=10)
            ax.axis("off")
        fig.tight_layout()
        fig.savefig(args.output, dpi=100)
        plt.close(fig)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
