"""What a run reports: the ``result.json`` schema, the ASE plot and the debug frames.

``summarize`` turns the signals Drake logged at every sampling instant (see
``diagrams.run``) into the ``result.json`` dictionary; docs/user-guide.md "Outputs"
documents every field.
"""

import json
import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

from systems.object_points import shape_error
from systems.pose_space import PLANAR, PoseSpace
from systems.servo_controller import ServoStatus


def wrap_angle(angle):
    """Angle difference(s) brought into [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def tracking_errors(reached: np.ndarray, commanded: np.ndarray, init_iterations: int,
                    space: PoseSpace = PLANAR) -> dict:
    """How well the robot reached each commanded pose by the next sampling instant: max
    and median, initialisation and servo phases apart. Planar: mm in x-y, mrad in theta;
    spatial: mm of the position, mrad of the rotation's angle."""
    if space.spatial:
        errors = np.array([space.error(r, c) for r, c in zip(reached, commanded, strict=True)
                           ]).reshape(-1, 6)
        names = ("position_mm", "rotation_mrad")
        distance = 1e3 * np.linalg.norm(errors[:, :3], axis=1)
        angle = 1e3 * np.linalg.norm(errors[:, 3:], axis=1)
    else:
        error = reached - commanded
        error[:, 2] = wrap_angle(error[:, 2])
        names = ("xy_mm", "theta_mrad")
        distance, angle = 1e3 * np.hypot(error[:, 0], error[:, 1]), 1e3 * np.abs(error[:, 2])
    summary = {}
    for phase, rows in (("initialisation", slice(0, init_iterations)),
                        ("servoing", slice(init_iterations, None))):
        if distance[rows].size:
            summary[phase] = {f"{names[0]}_max": float(distance[rows].max()),
                              f"{names[0]}_median": float(np.median(distance[rows])),
                              f"{names[1]}_max": float(angle[rows].max()),
                              f"{names[1]}_median": float(np.median(angle[rows]))}
    return summary


#: Iterations in a row, at the end of a run that did not converge, whose commands the
#: robot did not follow: the run ends ``robot_not_following``.
UNFOLLOWED_RUN = 5
#: A command asks for a visible move when it is this far from where the robot was:
#: (m, rad), combined as the larger of the two ratios.
VISIBLE_MOVE = (1e-3, 0.01)


def unfollowed_commands(poses: np.ndarray, commands: np.ndarray, space: PoseSpace) -> list[int]:
    """The iterations whose command the robot did not follow: it asked for a visible move
    (``VISIBLE_MOVE``) and the robot, one period later, had closed less than a tenth of it
    (an arm whose differential IK cannot go there: a joint limit, out of reach). ``poses``
    has one more row than ``commands`` (the pose each was issued from first)."""
    def size(error):
        return max(np.linalg.norm(error[:3]) / VISIBLE_MOVE[0],
                   np.linalg.norm(error[3:]) / VISIBLE_MOVE[1])

    missed = []
    for i, command in enumerate(commands):
        before, after = poses[i], poses[i + 1]
        if not (np.all(np.isfinite(before)) and np.all(np.isfinite(after))):
            continue
        asked = size(space.error(command, before))
        if asked > 1.0 and size(space.error(after, command)) > 0.9 * asked:
            missed.append(i)
    return missed


def summarize(*, scenario_name: str, method: str, seed: int, robot: str, sensor: str,
              servo, target_offset: np.ndarray, target_pose: np.ndarray,
              ase: np.ndarray, status: np.ndarray, commands: np.ndarray, poses: np.ndarray,
              termination_iteration: int | None, params: dict,
              frames: dict | None = None, recoveries: int = 0,
              depth_error: np.ndarray | None = None,
              max_sample_error: np.ndarray | None = None, lag: np.ndarray | None = None,
              bounds: dict | None = None, settles: int = 0,
              contours: dict | None = None, object_points: np.ndarray | None = None,
              target_points: np.ndarray | None = None) -> dict:
    """The ``result.json`` dictionary of one run from its logs: ``ase``, ``status``,
    ``max_sample_error`` (px), ``lag`` (the robot's distance from its command, m and rad)
    and ``commands`` at each iteration, ``poses`` at each sampling instant (one more
    entry: the initial pose first). ``frames``: the frame gate's counts per verdict;
    ``recoveries``: re-excitations after a stall; ``settles``: terminations met while the
    robot lagged; ``bounds``: ``max_sample_error_px`` and ``lag`` (m, rad) the termination
    allowed; ``contours``: the ``final`` (last usable frame's) and ``target`` contours.

    ``final_*`` describe the object at the end of the run (the last frame the servo used,
    ``final_ase_iteration``), ``termination_*`` the frame where the termination was met;
    both None when there was none. A run is ``converged`` when its termination was met on
    the target and the contours at the held pose are still on it, by their median (else it
    is ``unconfirmed``: an object that moved off the held pose, or noise that met the rule
    on lucky frames). Spatial
    poses (``servo``'s motion dimension 6) are reported as (x, y, z, roll, pitch, yaw) and
    their errors per axis (m; the rotation a world-frame rotation vector, rad).
    ``depth_error``: the RGB-D contour's RMS depth difference from the target at each
    iteration (m), reported for RGB-D runs as ``depth_error_mm`` and
    ``final_depth_error_mm``. ``object_points``: the object's shape points at each sampling
    instant (rows as ``poses``), ``target_points`` at the target: the true shape error
    (mm, ``shape_errors``), None where either is unknown."""
    space = servo.pose_space
    bounds = bounds or {}
    statuses = [ServoStatus(int(code)) for code in status]
    count = len(ase)
    largest = np.full(count, np.nan) if max_sample_error is None else np.asarray(
        max_sample_error, dtype=float)
    lag = np.full((count, 2), np.nan) if lag is None else np.asarray(lag, dtype=float)
    terminated = termination_iteration is not None
    iterations = termination_iteration + 1 if terminated else count
    num_coords = 2 * servo.num_samples
    used = [i for i, (a, code) in enumerate(zip(ase, statuses, strict=True))
            if np.isfinite(a) and code not in (ServoStatus.HOLDING, ServoStatus.LOST)]
    final_iteration = used[-1] if used else None

    def pose_at(i):
        """The pose the robot was at for iteration i's contour (the last logged without
        one; NaN when nothing was logged)."""
        if i is not None and i < len(poses):
            return np.asarray(poses[i], dtype=float)
        return np.asarray(poses[-1] if len(poses) else np.full(space.size, np.nan), dtype=float)

    def pose_error(pose):
        if not np.all(np.isfinite(pose)):
            return np.full(space.dimension, np.nan)
        if space.spatial:
            return space.error(pose, target_pose)
        error = pose - target_pose
        error[2] = wrap_angle(error[2])
        return error

    def value(values, i):
        return None if i is None or not np.isfinite(values[i]) else float(values[i])

    def rms_sample(i):  # RMS sample distance = ||c - c*|| / sqrt(K) = ASE 2K / sqrt(K)
        a = value(ase, i)
        return None if a is None else a * num_coords / np.sqrt(servo.num_samples)

    final_pose = pose_at(final_iteration)
    final_ase = value(ase, final_iteration)
    bound = bounds.get("max_sample_error_px", np.inf)
    # Still on target at the end: the frames from the termination on (the held pose), by
    # their median ASE and largest sample error (one noisy frame past the bound's 95 % does
    # not undo a convergence; an object that moved off the held pose does).
    held = [i for i in used if terminated and i >= termination_iteration]
    on_target_at_end = bool(held) and float(np.median(np.asarray(ase)[held])) < \
        servo.ase_threshold and not float(np.nanmedian(largest[held])) > bound
    # Converged: terminated on a frame below the threshold (the paper's rule can also be
    # met on one above it, e.g. a garbage frame), and the object still on target at the end.
    met = terminated and statuses[termination_iteration] == ServoStatus.CONVERGED
    converged = met and on_target_at_end
    last = statuses[-1] if statuses else ServoStatus.INITIALISING
    outcome = ("converged" if converged else "unconfirmed") if met else \
        "terminated_above_threshold" if terminated else {
            ServoStatus.STALLED: "stalled", ServoStatus.LOST: "lost"}.get(last, "max_iterations")
    missed = unfollowed_commands(np.asarray(poses), np.asarray(commands), space) \
        if space.spatial and len(poses) == len(commands) + 1 else []
    recent = set(range(max(len(commands) - UNFOLLOWED_RUN, servo.window_size), len(commands)))
    if missed and outcome != "converged" and recent and recent <= set(missed):
        outcome = "robot_not_following"  # the arm stopped following: not the camera's fault
    termination_pose = pose_at(termination_iteration) if terminated else None
    contours = contours or {}

    def lag_of(i):
        if i is None or not np.all(np.isfinite(lag[i])):
            return None
        return {"position_mm": 1e3 * float(lag[i][0]), "rotation_mrad": 1e3 * float(lag[i][1])}

    lag_bound = bounds.get("lag")
    return {
        "scenario": scenario_name,
        "method": method,
        "seed": seed,
        "robot": robot,
        "sensor": sensor,
        "iterations": iterations,
        "init_iterations": servo.window_size,
        "termination_iteration": termination_iteration,
        "ase": [float(a) if np.isfinite(a) else None for a in ase],
        "max_sample_error_px": [float(e) if np.isfinite(e) else None for e in largest],
        "servo_status": [code.name.lower() for code in statuses],
        "final_ase": final_ase,
        "final_ase_iteration": final_iteration,
        "final_rms_pixel_error": None if final_ase is None else
        final_ase * num_coords / np.sqrt(num_coords),
        "final_max_sample_error_px": value(largest, final_iteration),
        "final_rms_sample_error_px": rms_sample(final_iteration),
        "termination_ase": value(ase, termination_iteration),
        "termination_max_sample_error_px": value(largest, termination_iteration),
        "termination_rms_sample_error_px": rms_sample(termination_iteration),
        "termination_lag": lag_of(termination_iteration),
        "max_sample_error_bound_px": float(bound) if np.isfinite(bound) else None,
        "lag_bound": None if lag_bound is None else {
            "position_mm": 1e3 * float(lag_bound[0]), "rotation_mrad": 1e3 * float(lag_bound[1])},
        "lag_mm": [1e3 * float(v) if np.isfinite(v) else None for v in lag[:, 0]],
        "lag_mrad": [1e3 * float(v) if np.isfinite(v) else None for v in lag[:, 1]],
        "converged": converged,
        "termination": servo.termination,
        "dofs": servo.commanded_dofs,
        "motion_limited_iterations": statuses.count(ServoStatus.MOTION_LIMITED),
        "workspace_limited_iterations": statuses.count(ServoStatus.WORKSPACE_LIMITED),
        "holding_iterations": statuses.count(ServoStatus.HOLDING),
        "recovering_iterations": statuses.count(ServoStatus.RECOVERING),
        "settling_iterations": statuses.count(ServoStatus.SETTLING),
        "recoveries": recoveries,
        "settles": settles,
        "frames": frames or {},
        "tracking_error": tracking_errors(np.asarray(poses[1:]), np.asarray(commands),
                                          servo.window_size, space),
        **(depth_errors(depth_error, final_iteration, termination_iteration)
           if servo.rgbd else {}),
        **shape_errors(object_points, target_points, count, final_iteration,
                       termination_iteration),
        **({"unfollowed_commands": len(missed),
            "first_unfollowed_iteration": missed[0] if missed else None}
           if space.spatial else {}),
        "status": outcome,
        "target_offset": np.asarray(target_offset).tolist(),
        "target_pose": readable_poses(space, target_pose).tolist(),
        "final_pose": readable_poses(space, final_pose).tolist(),
        "final_pose_error": pose_error(final_pose).tolist(),
        "termination_pose": None if termination_pose is None else
        readable_poses(space, termination_pose).tolist(),
        "termination_pose_error": None if termination_pose is None else
        pose_error(termination_pose).tolist(),
        "final_contour": _contour_list(contours.get("final")),
        "target_contour": _contour_list(contours.get("target")),
        "pose": readable_poses(space, poses).tolist(),
        "pose_command": readable_poses(space, commands).tolist(),
        "params": strict_json(params),  # an .inf (no bound) as the file has it: null
    }


def significant(value: float | None, unit: str, digits: int = 3) -> str:
    """A number for people: ``digits`` significant digits (2.3e-05, not 0.000), or
    "none"."""
    return "none" if value is None else f"{value:.{digits}g} {unit}"


def summary_line(result: dict, output) -> str:
    """The one line a run prints: its outcome, and what a user checks of the object at the
    end: the ASE, the largest and RMS sample errors (and an RGB-D run's depths), and its
    true shape error where the plant knows it."""
    errors = [f"largest sample {significant(result['final_max_sample_error_px'], 'px')}",
              f"RMS {significant(result['final_rms_sample_error_px'], 'px')}"]
    if result.get("final_depth_error_mm") is not None:
        errors.append(f"depths {significant(result['final_depth_error_mm'], 'mm')} RMS")
    if result.get("final_shape_error_mm") is not None:
        errors.append(f"shape {significant(result['final_shape_error_mm']['max'], 'mm')} "
                      "max")
    final = significant(result["final_ase"], "px")
    if result["final_ase"] is not None:
        final += f" ({', '.join(errors)})"
    return (f"{result['scenario']}/{result['method']} seed {result['seed']}: "
            f"{result['status']} after {result['iterations']} iterations, final ASE {final}, "
            f"wall {result['wall_time_s']:.1f} s -> {output}")


def _contour_list(contour) -> list[float] | None:
    """A contour for result.json (None when there is none, or it is not finite)."""
    if contour is None or not np.all(np.isfinite(contour)):
        return None
    return [float(x) for x in contour]


def depth_errors(depth_error: np.ndarray | None, final_iteration: int | None,
                 termination_iteration: int | None = None) -> dict:
    """An RGB-D run's depth errors in mm: at each iteration (None where none), at the
    final iteration and at the termination's (None when there was none, or no log)."""
    if depth_error is None:
        return {"depth_error_mm": None, "final_depth_error_mm": None,
                "termination_depth_error_mm": None}
    millimetres = [1e3 * float(value) if np.isfinite(value) else None for value in depth_error]
    return {"depth_error_mm": millimetres, "final_depth_error_mm":
            None if final_iteration is None else millimetres[final_iteration],
            "termination_depth_error_mm": None if termination_iteration is None else
            millimetres[termination_iteration]}


def shape_errors(object_points: np.ndarray | None, target_points: np.ndarray | None,
                 count: int, final_iteration: int | None,
                 termination_iteration: int | None = None) -> dict:
    """The true shape error (mm, ``systems.object_points.shape_error``): its largest point
    distance at each of ``count`` iterations (``shape_error_mm``), and max and RMS at the
    final iteration (the last sampling instant without one) and at the termination's; the
    object's points there and at the target (m, N x 3); all None where the plant or the
    target cannot know the shape (a real arm, a given target contour)."""
    if object_points is None or target_points is None or not len(object_points):
        return {"shape_error_mm": None, "final_shape_error_mm": None,
                "termination_shape_error_mm": None, "final_object_points": None,
                "target_object_points": None}
    errors = [shape_error(row, target_points) for row in object_points]
    final = min(len(errors) - 1 if final_iteration is None else final_iteration,
                len(errors) - 1)

    def points(row) -> list[list[float]] | None:
        row = np.asarray(row, dtype=float).reshape(-1, 3)
        return row.tolist() if np.all(np.isfinite(row)) else None

    return {"shape_error_mm": [None if e is None else e["max"] for e in errors[:count]],
            "final_shape_error_mm": errors[final],
            "termination_shape_error_mm": None if termination_iteration is None else
            errors[min(termination_iteration, len(errors) - 1)],
            "final_object_points": points(object_points[final]),
            "target_object_points": points(target_points)}


def readable_poses(space: PoseSpace, poses) -> np.ndarray:
    """Pose vectors (one, or one per row) as people read them: planar ones as they are,
    spatial ones as (x, y, z, roll, pitch, yaw); NaN rows stay NaN."""
    poses = np.asarray(poses, dtype=float)
    if not space.spatial:
        return poses
    rows = poses.reshape(-1, space.size)
    readable = np.array([space.readable(row) if np.all(np.isfinite(row)) else
                         np.full(6, np.nan) for row in rows]).reshape(-1, 6)
    return readable.reshape(6) if poses.ndim == 1 else readable


def strict_json(value):
    """``value`` with every NaN or infinite float replaced by None (JSON has neither)."""
    if isinstance(value, dict):
        return {key: strict_json(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(item) for item in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def write_atomically(path: Path, write) -> None:
    """Call ``write(temporary_path)``, then rename the file to ``path`` (readers see the
    old file or the new one, never a part); the temporary file is removed on failure."""
    path = Path(path)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                                         suffix=path.suffix)
    os.close(handle)
    try:
        write(Path(temporary))
        os.chmod(temporary, 0o644)  # a temporary file is private; a result is not
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def write_json_atomically(path: Path, data: dict) -> None:
    """Write ``data`` to ``path`` as strict JSON (NaN and infinities as null) through a
    temporary file and a rename."""
    text = json.dumps(strict_json(data), indent=1, allow_nan=False)
    write_atomically(path, lambda temporary: temporary.write_text(text))


def plot_ase(result: dict, path: Path) -> None:
    """ASE per iteration: blue until termination, red after, dashed threshold; an RGB-D
    run's depth error on a second axis, dotted (written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ase = np.array([np.nan if a is None else a for a in result["ase"]], dtype=float)
    threshold = result["params"]["servo"]["ase_threshold"]
    end = result["iterations"]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(np.arange(end), ase[:end], color="tab:blue", label="before termination")
    if end < len(ase):
        ax.plot(np.arange(end - 1, len(ase)), ase[end - 1:], color="tab:red",
                label="after termination")
    ax.axhline(threshold, color="black", linestyle="--", linewidth=1,
               label=f"ASE = {threshold:g} px")
    ax.axvspan(0, result["init_iterations"], color="0.9", label="initialisation")
    ax.set_xlabel("iteration i")
    ax.set_ylabel("ASE (px)")
    handles = []
    if result.get("depth_error_mm"):
        depth = np.array([np.nan if d is None else d for d in result["depth_error_mm"]])
        depth_axis = ax.twinx()
        handles = depth_axis.plot(np.arange(len(depth)), depth, color="tab:green",
                                  linestyle=":", label="depth error (mm RMS)")
        depth_axis.set_ylabel("depth error (mm RMS)")
        depth_axis.set_ylim(bottom=0)
    policy = result.get("params", {}).get("servo", {}).get("step_policy", "constant")
    method = result["method"] + ("" if policy == "constant" else f" ({policy} step)")
    title = f"{result['scenario']} / {method} / seed {result['seed']}"
    outcome = f"{result['status']} after {result['iterations']} iterations"
    ax.set_title(f"{title}: {outcome}" if len(title) + len(outcome) < 60 else
                 f"{title}\n{outcome}")
    ax.legend(handles=ax.get_legend_handles_labels()[0] + handles, fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    try:
        write_atomically(path, lambda temporary: fig.savefig(temporary, dpi=120,
                                                             format="png"))
    finally:
        plt.close(fig)


def save_debug_frame(image: np.ndarray | None, size: tuple[int, int], closed: bool,
                     target_contour: np.ndarray, contour: np.ndarray, iteration: int,
                     status: ServoStatus, ase: float, path: Path) -> None:
    """The camera's view (``image``, RGB(A); a blank table when None, of ``size`` =
    (width, height)) with the target (red) and current (yellow) contours drawn, each
    edged in black so that it shows on any object and table colour."""
    if image is not None:
        image = cv2.cvtColor(np.ascontiguousarray(image[:, :, :3]), cv2.COLOR_RGB2BGR)
    else:
        image = np.full((size[1], size[0], 3), (204, 216, 216), np.uint8)
    for points, color in ((target_contour, (0, 0, 230)), (contour, (0, 230, 255))):
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        seen = np.all(np.isfinite(points), axis=1)  # a hidden sample (NaN) is not drawn
        index = np.arange(len(points))
        pairs = np.column_stack([index, np.roll(index, -1)])[:None if closed else -1]
        pairs = pairs[seen[pairs[:, 0]] & seen[pairs[:, 1]]]
        pixels = np.round(np.where(seen[:, None], points, 0.0)).astype(np.int32)
        for ink, grow in (((0, 0, 0), 1), (color, 0)):  # a black edge, then the colour
            for a, b in pairs:
                cv2.line(image, tuple(map(int, pixels[a])), tuple(map(int, pixels[b])), ink,
                         1 + 2 * grow, cv2.LINE_AA)
            for p in pixels[seen]:
                cv2.circle(image, tuple(int(x) for x in p), 2 + grow, ink, -1, cv2.LINE_AA)
    text = f"i={iteration} {status.name.lower()} ASE={ase:.3f} px"
    (width, height), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.6, 1)
    cv2.rectangle(image, (4, 4), (16 + width, 30), (245, 245, 245), -1)  # legible anywhere
    cv2.putText(image, text, (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (20, 20, 20), 1,
                cv2.LINE_AA)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), image)
