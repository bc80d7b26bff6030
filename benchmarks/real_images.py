"""The cable extraction on real photographs: the Ariadne cables dataset format.

    python -m benchmarks.real_images --dataset DIR [--output OUT] [--segmentation auto]

``DIR`` is a folder the user downloaded (e.g. a clone of ``m4nh/cables_dataset``: it
carries no licence, so nothing of it is in this repository and the benchmark downloads
nothing). Every folder below it with ``NNNNN.jpg``, ``NNNNN.txt`` (one row per cable:
``K x0 y0 ... xK yK``, ordered spline control points) and ``NNNNN_mask_N.png`` (one
mask per cable) is read. Each cable whose mask stays 10 px from the image border (fully
visible) is extracted (``--method geodesic``: the cheapest path between the ends,
``systems.geodesic``; ``mask``: the segmented blob's sides)
from its two annotated ends (the known ends), twice: the first frame (the whole image
searched) and a tracked frame (the region of interest the tracker would have: the true
mask dilated by 15 px). Each record says the status, the mean and max distance (px)
from the K samples to the annotated centre line (the interpolating spline through the
control points), whether another cable crosses it, and its colour (``dark`` or a hue
class). ``OUT/results.json`` holds the records and a summary; ``OUT/overlays/`` one PNG
per image (green: ok, red: rejected or lost; the annotated centre line in yellow).
"""

import sys
from pathlib import Path

import cv2
import numpy as np
from scipy.interpolate import splev, splprep
from tqdm import tqdm

from diagrams.cli import (
    OneLineErrorParser,
    description,
    path_text,
    show_progress,
    writable_directory,
    writable_file,
)
from diagrams.results import write_json_atomically
from systems.contour_extractor import centre_line_of, extract_open_contour
from systems.geodesic import geodesic_centre_line
from systems.image_stage import ExtractionStatus
from systems.segmentation import Segmentation

K = 50
BORDER = 10  # px
HUES = (("red", 0, 8), ("orange", 8, 20), ("yellow", 20, 35), ("green", 35, 85),
        ("blue", 85, 130), ("purple", 130, 165), ("red", 165, 181))


def read_cables(text: str, name: str = "labels") -> list[np.ndarray]:
    """Control points (K, 2) per cable from an Ariadne ``NNNNN.txt`` (``name``: for the
    message); a ValueError naming the line when one is not ``K x0 y0 ... xK yK``."""
    cables = []
    for number, line in enumerate(text.splitlines(), start=1):
        try:
            values = np.array([float(v) for v in line.split()])
        except ValueError:
            raise ValueError(f"{name} line {number}: not numbers") from None
        if not values.size:
            continue
        count = values[0]
        if not (np.all(np.isfinite(values)) and count == int(count) and
                2 <= count <= 10_000 and values.size == 1 + 2 * int(count)):
            raise ValueError(f"{name} line {number}: expected K x0 y0 ... xK yK (K a whole "
                             "number of control points, 2 to 10000, all finite)")
        cables.append(values[1:].reshape(int(count), 2))
    return cables


def centre_line(points: np.ndarray, samples: int = 2000) -> np.ndarray:
    """The interpolating spline through the control points (a polyline if fewer than 4)."""
    if len(points) < 4:
        t = np.linspace(0, 1, samples)
        s = np.linspace(0, 1, len(points))
        return np.column_stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])])
    tck, _ = splprep(points.T, s=0, k=3)
    return np.column_stack(splev(np.linspace(0, 1, samples), tck))


def distances_to(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance of each point to a dense polyline (to its nearest vertex)."""
    return np.min(np.linalg.norm(points[:, None, :] - polyline[None, :, :], axis=2), axis=1)


def colour_class(rgb: np.ndarray, mask: np.ndarray) -> str:
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2HSV)[mask > 0]
    h, s, v = np.median(hsv, axis=0)
    if v < 100 and s < 110:
        return "dark"
    if s < 50:
        return "white" if v > 170 else "grey"
    return next(name for name, low, high in HUES if low <= h < high)


def crossed(masks: list[np.ndarray], index: int) -> bool:
    """Whether another cable's mask touches this one's (a crossing), beyond 20 px."""
    others = np.zeros_like(masks[index])
    for j, other in enumerate(masks):
        if j != index:
            others |= other
    touching = cv2.dilate(others, np.ones((5, 5), np.uint8)) & masks[index]
    return int(np.count_nonzero(touching)) > 20


def evaluate(contour: np.ndarray, status: ExtractionStatus, reference: np.ndarray) -> dict:
    if status != ExtractionStatus.OK:
        return {"status": status.name.lower(), "mean_px": None, "max_px": None}
    d = distances_to(contour.reshape(-1, 2), reference)
    return {"status": "ok", "mean_px": float(d.mean()), "max_px": float(d.max())}


def images_in(dataset: Path) -> list[Path]:
    return sorted(p for p in dataset.rglob("*.jpg")
                  if p.with_suffix(".txt").is_file() and p.stem.isdigit())


def extractor(method: str, segmentation: Segmentation):
    """(rgb, ends, roi) -> (contour, status, roi) of the chosen method."""
    if method == "geodesic":
        return lambda rgb, ends, roi: geodesic_centre_line(rgb, ends, K, roi)
    return lambda rgb, ends, roi: extract_open_contour(rgb, ends, K, roi, segmentation)


def run(dataset: Path, segmentation: Segmentation, output: Path | None,
        progress: bool, method: str = "geodesic") -> tuple[list[dict], dict]:
    records, extract = [], extractor(method, segmentation)
    for path in tqdm(images_in(dataset), desc="images", disable=not progress):
        bgr = cv2.imread(str(path))
        if bgr is None:
            raise ValueError(f"unreadable image {path}")
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        cables = read_cables(path.with_suffix(".txt").read_text(), str(path.with_suffix(".txt")))
        masks = [cv2.imread(str(path.with_name(f"{path.stem}_mask_{n}.png")), 0)
                 for n in range(len(cables))]
        masks = [np.zeros(rgb.shape[:2], np.uint8) if m is None else
                 np.where(m > 127, 255, 0).astype(np.uint8) for m in masks]
        overlay = bgr.copy()
        h, w = rgb.shape[:2]
        for n, points in enumerate(cables):
            v, u = np.nonzero(masks[n])
            if len(u) == 0 or (u.min() < BORDER or v.min() < BORDER or u.max() > w - 1 - BORDER
                               or v.max() > h - 1 - BORDER):
                continue  # only fully visible cables: mask and all, 10 px inside
            reference, ends = centre_line(points), points[[0, -1]].ravel()
            kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (31, 31))
            roi = cv2.dilate(masks[n], kernel)
            first = extract(rgb, ends, None)
            tracked = extract(rgb, ends, roi)
            on_mask = centre_line_of(masks[n], ends, K)
            record = {"image": str(path.relative_to(dataset)), "cable": n,
                      **evaluate(first[0], first[1], reference),
                      "crossed": crossed(masks, n), "color": colour_class(rgb, masks[n]),
                      "tracked": evaluate(tracked[0], tracked[1], reference),
                      "true_mask": evaluate(on_mask[0], on_mask[1], reference)}
            records.append(record)
            cv2.polylines(overlay, [np.round(reference).astype(np.int32)], False,
                          (0, 220, 255), 1)
            if record["status"] == "ok":
                for u, v in first[0].reshape(-1, 2):
                    cv2.circle(overlay, (int(round(u)), int(round(v))), 2, (0, 200, 0), -1)
            for u, v in points[[0, -1]]:
                cv2.circle(overlay, (int(u), int(v)), 5,
                           (0, 200, 0) if record["status"] == "ok" else (0, 0, 230), 1)
        if output is not None:
            target = output / "overlays" / f"{path.parent.name}_{path.stem}.png"
            target.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(target), overlay)
    return records, summarize(records)


def _rates(rows: list[dict], key: str | None) -> dict:
    results = [row if key is None else row[key] for row in rows]
    ok = [r for r in results if r["status"] == "ok"]
    return {"cables": len(rows), "ok": len(ok),
            "ok_within_10px": sum(r["max_px"] < 10.0 for r in ok),
            "ok_beyond_10px": sum(r["max_px"] >= 10.0 for r in ok),
            "rejected": sum(r["status"] == "contour_rejected" for r in results),
            "lost": sum(r["status"] == "object_lost" for r in results),
            "median_mean_px": float(np.median([r["mean_px"] for r in ok])) if ok else None}


def summarize(records: list[dict]) -> dict:
    groups = {"uncrossed_dark": [r for r in records if r["color"] == "dark" and not r["crossed"]],
              "crossed_dark": [r for r in records if r["color"] == "dark" and r["crossed"]],
              "uncrossed_coloured": [r for r in records
                                     if r["color"] != "dark" and not r["crossed"]],
              "crossed_coloured": [r for r in records if r["color"] != "dark" and r["crossed"]]}
    return {name: {"first_frame": _rates(rows, None), "tracked_roi": _rates(rows, "tracked"),
                   "true_mask": _rates(rows, "true_mask")} for name, rows in groups.items()}


def main(argv=None) -> int:
    parser = OneLineErrorParser(prog="python -m benchmarks.real_images",
                                     description=description(__doc__))
    parser.add_argument("--dataset", type=Path, required=True,
                        help="folder with the Ariadne-format images (downloaded by you)")
    parser.add_argument("--output", type=path_text, default=None,
                        help="folder for results.json and overlays/ (default: none)")
    parser.add_argument("--method", choices=("geodesic", "mask"), default="geodesic",
                        help="geodesic: the cheapest path between the ends on the colour "
                             "model (default); mask: segmentation, the blob, its sides")
    parser.add_argument("--segmentation", default="auto",
                        help="mask method: dark | bright | auto | hsv:H1,S1,V1,H2,S2,V2 "
                             "(default auto)")
    parser.add_argument("--json", type=path_text, default=None, metavar="FILE",
                        help="also write the summary alone (no per-image records) to FILE, "
                             "for the docs' table (benchmarks.tables)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--check", action="store_true",
                        help="check the flags and the dataset folder, extract nothing")
    args = parser.parse_args(argv)
    try:
        segmentation = Segmentation.parse(args.segmentation)
        if not args.dataset.is_dir() or not images_in(args.dataset):
            raise ValueError(f"--dataset {args.dataset}: no NNNNN.jpg with its NNNNN.txt "
                             "below it (the Ariadne format)")
        if args.output is not None:
            writable_directory(args.output, "--output")
        if args.json is not None:
            writable_file(args.json, "--json")
        if args.check:
            print(f"would extract the cables of {len(images_in(args.dataset))} images below "
                  f"{args.dataset} ({args.method})")
            return 0
        records, summary = run(args.dataset, segmentation, args.output, show_progress(args.quiet),
                               args.method)
    except (ValueError, OSError) as error:
        parser.exit(2, f"{parser.prog}: error: {' '.join(str(error).split())}\n")
    for name, modes in summary.items():
        for mode, rates in modes.items():
            print(f"{name:20} {mode:12} " + " ".join(f"{k}={v}" for k, v in rates.items()))
    if args.output is not None:
        write_json_atomically(args.output / "results.json",
                              {"method": args.method, "segmentation": args.segmentation,
                               "records": records,
                               "summary": summary})
    if args.json is not None:
        write_json_atomically(args.json, {
            "dataset": args.dataset.resolve().name, "method": args.method,
            "segmentation": args.segmentation, "images": len(images_in(args.dataset)),
            "summary": summary})
    return 0


GROUPS = (("uncrossed_dark", "dark, uncrossed"), ("crossed_dark", "dark, crossed"),
          ("uncrossed_coloured", "coloured, uncrossed"), ("crossed_coloured", "coloured, crossed"))


def render(numbers: dict) -> list[tuple[str, str]]:
    """The docs' table of a ``--json`` file (``benchmarks.tables``): per group of cables,
    the first frame's (the whole image searched) and the tracked frame's (the true mask's
    neighbourhood as region of interest) counts."""
    from benchmarks.experiments.common import table

    rows = []
    for key, name in GROUPS:
        for mode, label in (("first_frame", "first frame"), ("tracked_roi", "tracked")):
            rates = numbers["summary"][key][mode]
            median = rates["median_mean_px"]
            rows.append([name, label, rates["cables"], rates["ok_within_10px"],
                         rates["ok_beyond_10px"], rates["rejected"], rates["lost"],
                         "-" if median is None else f"{median:.2f}"])
    return [("table", table(["cables", "frame", "n", "ok within 10 px", "ok beyond 10 px",
                             "rejected", "lost", "median mean px (ok)"], rows)),
            ("setup", f"{numbers['images']} images of `{numbers['dataset']}`, method "
                      f"{numbers['method']} (segmentation {numbers['segmentation']}).")]


if __name__ == "__main__":
    sys.exit(main())
