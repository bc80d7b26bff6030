"""Write the planar regression's reference runs, and show that the comparison holds under
other OpenBLAS kernels.

    python -m benchmarks.planar_reference --reason "why the planar results changed"
        [--kernels Haswell SandyBridge Prescott]

Runs every case of ``benchmarks.experiments.regression`` here and writes them to
``docs/results/planar_reference.json`` with the reason, then runs them again in a process
per kernel (``OPENBLAS_CORETYPE``; the same machine, other floating-point kernels) and
records how each departs from the reference: the largest relative ASE difference, the
largest commanded-pose difference, and what the comparison says. Change the reference only
with a reason a reader can check (docs/results.md "Planar regression").
"""

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.experiments.common import table
from benchmarks.experiments.regression import (
    REFERENCE,
    case_records,
    differences,
    tolerance,
    write_reference,
)
from diagrams.cli import OneLineErrorParser, description, path_text, show_progress

#: x86-64 kernels of numpy's OpenBLAS that any x86-64 CPU with AVX2 runs (the default is
#: the CPU's own, e.g. SkylakeX or Zen).
KERNELS = ("Haswell", "SandyBridge", "Prescott")


def departure(label: str, found: dict, known: dict) -> dict:
    """How far one run of case ``label`` is from its reference: the largest relative ASE
    and absolute commanded-pose differences over the compared iterations, and the
    comparison's verdict (``differences``)."""
    allowed = tolerance(label)
    limit = min(len(found["ase"]), len(known["ase"]), allowed.compared or 10**9)
    ase = np.array([np.nan if a is None else a for a in found["ase"][:limit]], dtype=float)
    ref = np.array([np.nan if a is None else a for a in known["ase"][:limit]], dtype=float)
    poses = np.asarray(found["pose_command"][:limit], dtype=float)
    ref_poses = np.asarray(known["pose_command"][:limit], dtype=float)
    both = np.isfinite(ase) & np.isfinite(ref)
    return {"ase_relative": float(np.max(np.abs(ase - ref)[both] /
                                         np.maximum(np.abs(ref[both]), 1e-12), initial=0.0)),
            "pose": float(np.nanmax(np.abs(poses - ref_poses), initial=0.0))
            if poses.shape == ref_poses.shape else None,
            "status": found["status"], "differences": differences(found, known, allowed)}


def main(argv=None) -> int:
    parser = OneLineErrorParser(prog="python -m benchmarks.planar_reference",
                                description=description(__doc__))
    parser.add_argument("--reason", default=None,
                        help="why the reference changes (recorded in the file; required "
                             "unless --records)")
    parser.add_argument("--kernels", nargs="*", default=list(KERNELS), metavar="KERNEL",
                        help=f"OpenBLAS kernels to run the cases under too (default: "
                             f"{' '.join(KERNELS)}; none: --kernels with no name)")
    parser.add_argument("--records", type=path_text, default=None, metavar="FILE",
                        help="run the cases here and write their records to FILE, nothing "
                             "else (what each kernel's process does)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    progress = show_progress(args.quiet)
    if args.records is not None:
        records = case_records(progress=progress)
        args.records.write_text(json.dumps(records))
        return 0
    if not args.reason or not args.reason.strip():
        parser.error("--reason is required: say why the planar results change")
    if any(not kernel.isalnum() for kernel in args.kernels):
        parser.error(f"--kernels takes OpenBLAS core names (e.g. {' '.join(KERNELS)})")
    cases = case_records(progress=progress)
    kernels = {}
    for kernel in args.kernels:
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "records.json"
            ran = subprocess.run([sys.executable, "-m", "benchmarks.planar_reference",
                                  "--records", str(path), "--quiet"], capture_output=True,
                                 text=True, env={**os.environ, "OPENBLAS_CORETYPE": kernel})
            if ran.returncode != 0:  # its last line says why (VTK's warnings come before)
                parser.exit(1, f"{parser.prog}: the cases under {kernel} failed: "
                               f"{(ran.stderr.strip().splitlines() or ['no output'])[-1]}\n")
            found = json.loads(path.read_text())
        kernels[kernel] = {label: departure(label, record, cases[label])
                           for label, record in found.items()}
        print(f"{kernel}: {sum(not d['differences'] for d in kernels[kernel].values())} of "
              f"{len(found)} cases agree")
    write_reference(cases, args.reason.strip(), kernels)
    print(f"wrote {REFERENCE}")
    return 0


def render(numbers: dict) -> list[tuple[str, str]]:
    """The docs' table of the reference file (``benchmarks.tables``): per kernel, the cases
    that agree and the largest differences (of the cases compared exactly, and of the
    marginal ones)."""
    rows = []
    for kernel, cases in numbers["kernels"].items():
        exact = {label: d for label, d in cases.items() if not tolerance(label).marginal}
        marginal = {label: d for label, d in cases.items() if tolerance(label).marginal}
        rows.append([kernel, f"{sum(not d['differences'] for d in cases.values())}/{len(cases)}",
                     f"{max(d['ase_relative'] for d in exact.values()):.1e}",
                     f"{max(d['pose'] for d in exact.values()):.1e}",
                     ", ".join(f"{label}: {d['status']}" for label, d in marginal.items())])
    return [("kernels", table(["OpenBLAS kernel", "agree", "largest ASE difference (relative)",
                               "largest pose difference (m, rad)", "marginal cases ended"],
                              rows)),
            ("reason", f"The reference's reason: {numbers['reason']}")]


if __name__ == "__main__":
    sys.exit(main())
