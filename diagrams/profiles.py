"""Profiles: one switch for a whole reading of the method.

``profile: default`` is ours: the scenario's values, with the adaptive step policy, the
robust termination, the frame gate, recoveries and the safety nets. ``profile: paper``
(``--profile paper``) sets everything the paper does and nothing beyond it, listed here
once (``PAPER``); it is laid over the scenario file, under every flag, ``--scenario-text``
and ``--set`` (they still win). What the paper profile keeps of ours is bookkeeping that
changes no motion: the stall detector ends a run the paper's rule would let run forever
(reported ``stalled``), and motions are estimated in units of the initial amplitudes
(``servo.normalize_motions``, the units of Tikhonov's lambda, which the paper leaves open).
"""

from diagrams.overrides import Override

PROFILES = ("default", "paper")

#: The paper's loop: (key, value, why), each a ``--set``.
PAPER = (
    ("servo.gain", "0.01", "alpha = 0.01 (Sect. 6)"),
    ("servo.step_policy", "constant", "the same alpha at every step"),
    ("servo.control", "normalized",
     "Sect. 5: 'we also normalize the computed control action and then multiply by the same "
     "gain factor 0.01', read as applying to every method compared (docs/design.md)"),
    ("servo.termination", "paper",
     "ASE_i < 1 px and ASE_{i+1} >= ASE_i on every frame; no frame gate (a frame without a "
     "contour is still skipped)"),
    ("servo.max_sample_error_px", ".inf",
     "the ASE alone terminates, no bound on the largest sample error"),
    ("servo.max_depth_error_mm", "null", "nor on an RGB-D contour's depths"),
    ("servo.recoveries", "0", "no re-excitation after a stall"),
    ("servo.local_target_norm", "l1", "Psi of Algorithm 1 as written: sums of |s^p_j|"),
    ("servo.excitation", "0.0", "no persistent excitation"),
    ("servo.motion_limit_factor", ".inf", "no per-iteration motion limit"),
    ("servo.max_lead", ".inf", "no anti-windup: each step from the last command"),
    ("estimator_pose", "commanded", "the pose window r_{i+1} = r_i + dr_i"),
    ("contour_start", "ray", "closed contours start where the ray grasp point -> centroid "
                             "leaves them"),
)
#: ... and, for an object that has one, no reach of its own beyond the robot's workspace.
PAPER_OBJECT = (("object.max_reach_fraction", ".inf",
                 "no clamp to the held object's reach (only the robot's workspace)"),)


def profile_overrides(scenario) -> list[Override]:
    """The overrides of ``scenario.profile`` (none for ``default``), written out for this
    scenario (its kinds' tags)."""
    if scenario.profile == "default":
        return []
    settings = list(PAPER)
    if hasattr(scenario.object, "max_reach_fraction"):
        settings += PAPER_OBJECT
    overrides = (Override.set(f"{key}={value}", f"profile paper: {key}={value} ({why})")
                 for key, value, why in settings)
    return [Override.text(override.overlay(scenario), override.origin)
            for override in overrides]
