"""The cable extraction on real photographs: the Ariadne cables dataset format.

    python -m benchmarks.real_images --dataset DIR [--output OUT] [--segmentation auto]
        [--method geodesic|mask] [--edges pixel|subpixel] [--baseline OLD/results.json]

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
``--edges subpixel`` (the mask method) moves the blob's sides onto the image's edges
before they are averaged (``systems.subpixel``). ``--baseline`` compares each cable with
its record in an earlier run's ``results.json`` (another method, other edges): how many
changed from ok within 10 px, ok beyond 10 px (trusted but wrong), rejected or lost to
which, and the change of the mean distance of the cables ok in both.
"""

import json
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
from systems.contour_extractor import EDGES, centre_line_of, extract_open_contour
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


def extractor(method: str, segmentation: Segmentation, edges: str = "pixel"):
    """(rgb, ends, roi) -> (contour, status, roi) of the chosen method (``edges``: the
    mask method's, of ``EDGES``)."""
    if method == "geodesic":
        return lambda rgb, ends, roi: geodesic_centre_line(rgb, ends, K, roi)
    return lambda rgb, ends, roi: extract_open_contour(rgb, ends, K, roi, segmentation,
                                                       edges=edges)


def run(dataset: Path, segmentation: Segmentation, output: Path | None,
        progress: bool, method: str = "geodesic",
        edges: str = "pixel") -> tuple[list[dict], dict]:
    records, extract = [], extractor(method, segmentation, edges)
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
    parser.add_argument("--edges", choices=EDGES, default="pixel",
                        help="mask method: the blob's sides on the segmented pixels' "
                             "boundary (pixel, default) or on the image's edges (subpixel)")
    parser.add_argument("--baseline", type=Path, default=None, metavar="FILE",
                        help="an earlier run's OUT/results.json: count how each cable's "
                             "outcome changed against it")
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
        if args.edges != "pixel" and args.method != "mask":
            raise ValueError(f"--edges {args.edges} needs --method mask (the geodesic "
                             "path has no sides to move)")
        baseline = None if args.baseline is None else read_baseline(args.baseline)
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
                               args.method, args.edges)
    except (ValueError, OSError) as error:
        parser.exit(2, f"{parser.prog}: error: {' '.join(str(error).split())}\n")
    for name, modes in summary.items():
        for mode, rates in modes.items():
            print(f"{name:20} {mode:12} " + " ".join(f"{k}={v}" for k, v in rates.items()))
    run_of = {"method": args.method, "edges": args.edges, "segmentation": args.segmentation}
    compared = {} if baseline is None else {
        "baseline": against_baseline(records, baseline)}
    for mode in ("first_frame", "tracked_roi") if baseline is not None else ():
        changed = {f"{a}_to_{b}": compared["baseline"][mode]["transitions"][f"{a}_to_{b}"]
                   for a in OUTCOMES for b in OUTCOMES if a != b}
        print(f"against the baseline, {mode}: " + (" ".join(
            f"{k}={v}" for k, v in changed.items() if v) or "no outcome changed"))
    if args.output is not None:
        write_json_atomically(args.output / "results.json",
                              {**run_of, "records": records, "summary": summary, **compared})
    if args.json is not None:
        write_json_atomically(args.json, {
            "dataset": args.dataset.resolve().name, **run_of,
            "images": len(images_in(args.dataset)), "summary": summary, **compared})
    return 0


#: A record's outcome, as the comparison with a baseline counts it.
OUTCOMES = ("within", "beyond", "rejected", "lost")
OUTCOME_NAMES = {"within": "ok within 10 px", "beyond": "ok beyond 10 px",
                 "rejected": "rejected", "lost": "lost"}


def outcome(result: dict) -> str:
    """ok within 10 px, ok beyond 10 px (trusted but wrong), rejected or lost."""
    if result["status"] == "ok":
        return "within" if result["max_px"] < 10.0 else "beyond"
    return "rejected" if result["status"] == "contour_rejected" else "lost"


def read_baseline(path: Path) -> dict:
    """An earlier run's records, keyed by (image, cable); a ValueError naming the file when
    it is not a ``results.json`` of this benchmark."""
    try:
        records = json.loads(path.read_text())["records"]
        return {(r["image"], r["cable"]): r for r in records}
    except (ValueError, KeyError, TypeError) as error:
        raise ValueError(f"--baseline {path}: not a results.json of this benchmark "
                         f"({error})") from None


def against_baseline(records: list[dict], baseline: dict) -> dict:
    """Per frame (first, tracked): how many cables went from each outcome of the baseline to
    each of this run's (``OUTCOMES``; "a_to_b", the unchanged ones too), and the median
    change (px) of the mean distance of the cables ok in both; cables the baseline lacks
    are counted apart."""
    shared = [(record, baseline[key]) for record in records
              if (key := (record["image"], record["cable"])) in baseline]
    numbers = {"cables": len(shared), "not_in_baseline": len(records) - len(shared)}
    for mode, key in (("first_frame", None), ("tracked_roi", "tracked")):
        pairs = [(old if key is None else old[key], new if key is None else new[key])
                 for new, old in shared]
        counts = {f"{a}_to_{b}": 0 for a in OUTCOMES for b in OUTCOMES}
        for old, new in pairs:
            counts[f"{outcome(old)}_to_{outcome(new)}"] += 1
        changes = [new["mean_px"] - old["mean_px"] for old, new in pairs
                   if old["status"] == new["status"] == "ok"]
        numbers[mode] = {"transitions": counts, "median_mean_change_px":
                         float(np.median(changes)) if changes else None}
    return numbers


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
    edges = numbers.get("edges", "pixel")
    parts = [("table", table(["cables", "frame", "n", "ok within 10 px", "ok beyond 10 px",
                              "rejected", "lost", "median mean px (ok)"], rows)),
             ("setup", f"{numbers['images']} images of `{numbers['dataset']}`, method "
                       f"{numbers['method']}" + (f", {edges} edges" if edges != "pixel" else "")
                       + f" (segmentation {numbers['segmentation']}).")]
    if "baseline" in numbers:
        parts.append(("baseline", _baseline_text(numbers["baseline"])))
    return parts


def _baseline_text(compared: dict) -> str:
    """The comparison with the baseline in a sentence per frame: the outcomes that
    changed (none: each cable's outcome is the baseline's) and the mean distance's change."""
    sentences = [f"Against the baseline ({compared['cables']} cables in both):"]
    for mode, label in (("first_frame", "first frame"), ("tracked_roi", "tracked")):
        numbers = compared[mode]
        changed = [f"{n} {OUTCOME_NAMES[a]} to {OUTCOME_NAMES[b]}"
                   for key, n in numbers["transitions"].items()
                   for a, b in [key.split("_to_")] if a != b and n]
        change = numbers["median_mean_change_px"]
        sentences.append(
            f"{label}: " + ("no cable's outcome changed" if not changed else ", ".join(changed))
            + ("" if change is None else
               f"; the mean distance of the cables ok in both changed by {change:+.3f} px "
                "(median)") + ".")
    return " ".join(sentences)


if __name__ == "__main__":
    sys.exit(main())
