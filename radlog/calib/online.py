"""Online calibration: the extrinsic solved over sliding time windows, and a change-point test for decalibration.

Pure numpy (no I/O).  :func:`window_bounds` cuts the pairs' time span into windows of ``window_s`` seconds that
advance by ``step_s``; :func:`solve_windows` solves each window with :func:`radlog.geometry.pnp.solve_extrinsic`
and feeds the change-point test (:class:`ChangeDetector`).

The test does not use the overlapping windows: a 30 s window moves only a sixth of the way towards a new mount
per 5 s step, and overlapping estimates are correlated.  It uses **detection blocks**: the pairs are cut into
consecutive, disjoint blocks of ``detect_block_s`` (default: half the step), and each block with at least
``min_block_pairs`` pairs gives one deviation from the reference.

Block estimates (``test``):

* ``rotation`` (default): a 0.5° jump of the mount is a rotation, and over a few seconds of pairs the
  translation is barely observed (its error leaks into a free 6-DOF block's rotation).  Each block is a robust
  rotation-only fit (:func:`fit_rotation`: IRLS with a Cauchy loss on the residuals whitened by the radar noise
  model, Mahalanobis gate, a weak prior that keeps the barely seen roll about the optical axis in check) about
  a base pose — one full solve over the pairs of the reference's first ``reference_blocks`` blocks (or the
  nominal) — with the translation held at the base's; the deviation is ``δω [3]`` (rad, camera frame, left
  perturbation) with its covariance ``Σ_k`` (3×3, inflated by ``max(1, χ²/dof)``).
* ``pose``: each block solved on its own (6-DOF), deviation ``ξ = (log(R_k R_refᵀ), t_k − t_ref)`` [6].

Real pairs are not the independent Gaussian pairs the noise model describes: outliers come in bursts, and the
same object is tracked over many frames, so its error (the box centre is not the radar's scattering centre)
is shared by all its pairs and persists over blocks.  What keeps the test honest on them:

* **per-pair sigmas**: the blocks (and the base solve) weight each pair by its own 1σ (the pairs table's
  ``sigma_*`` columns, from the matcher's point model: a car's box centre scatters ten times a person's);
* **object biases** (``object_biases``, with the pairs' objects and offset spreads: ``radlog solve`` gives the
  camera tracks and the point model's ``bias_*``, as for the batch covariance): each block's covariance carries
  the offsets its objects' pairs share (:func:`fit_rotation`), so that a block of a near person and a turning car
  counts for what their offsets leave — tens of px for a person at 5 m — and not for a hundred independent pairs;
  which blocks deserve less trust then follows from each block's own objects, where one scale for all blocks
  (below) can only give the average;
* **per-axis self-normalisation**: ``d²_k = ξ_kᵀ (D (Σ_k + Σ_ref) D)⁻¹ ξ_k`` with
  ``D = diag(√ĉ_j)``, ``ĉ_j`` the robust scale (:func:`robust_axis_scales`) of ``ξ_kj² / Σ_k,jj`` over the
  blocks seen in control, at least ``scale_floor`` (1 for blocks without object biases, 0.3 with them: a block's
  deviation from a reference of the same objects holds less of their offsets than whole objects' spreads say)
  (the reference blocks about their median, leave-one-out corrected, then every block tested while in control):
  the data, not the noise model, sets the scale of each axis (outlier blocks are clipped);
* **the statistic** (``statistic``):

  - ``glr`` (default): ``G_k = max_m G_{k,m}``, the likelihood ratio of one shift common to the latest ``m ≤
    glr_blocks`` blocks, ``G_{k,m} = zᵀ (F_m (A⁻¹ + Σ_ref) F_m)⁻¹ z`` with ``A = Σ I_j``, ``z = A⁻¹ Σ I_j x_j``
    (each block's ``x_j`` clipped, so that no single block can raise an alarm: in a window of ``m`` blocks at
    ``d² ≤ glr_cap · h · m · f_m``, ``glr_clip = "window"``, the default; see below), and
    ``F_m = diag(√f_m)``: the **window scales**, how much more the mean of ``m`` consecutive in-control blocks
    scatters than independent blocks would (blocks that share objects are correlated; taken as independent,
    a window of 4 real blocks claims twice the precision it has), robust scales of the in-control windows,
    shrunk towards 1.  An alarm when ``G_k > h`` (``glr_threshold``); in control while ``G_k`` is at most the
    95 % point of χ²; the change time is the start of the window that fired;
  - ``cusum``: ``S_k = max(0, S_{k−1} + min(d²_k, κ + c) − κ)`` (``κ = cusum_drift``, ``c = cusum_cap``), an
    alarm when ``S_k > h`` (``cusum_threshold``); in control while ``S = 0``; the change time is the end of
    the last block at which ``S`` was 0;
* **track debiasing** (``track_debias``, off by default; with the pairs' camera tracks): each pair's pixel is
  corrected by its track's bias — the track's block-median residuals at the base pose over the earlier
  in-control blocks, pair-weighted and exponentially forgotten (memory ``track_memory_s``), frozen while out of
  control — and pairs of tracks not seen before are left out.  On the real chain it does not pay: the box-centre
  error of a track wanders within seconds (a person's, a car's as it turns), so the bias barely lowers a
  block's scatter, while leaving out new tracks starves the test (on 10 minutes of street, 4 of 240 blocks were
  tested) and the biases learnt after a jump absorb it;
* blocks with fewer than ``min_block_pairs`` pairs (or inliers) are skipped;
* the running reference's base is solved with a relaxed collinearity limit (``base_collinearity_ratio``): on a
  street every object sits on one image row, the solver refuses the pose, and the test would never start.

**What a log lets the test see** (``ChangeStatus.detectable_rotation_deg``, per block; in /calib/result, and
summarised in extrinsic.json's ``online.detectable_rotation``): the smallest mount rotation about camera x or y
that the GLR would flag within its horizon if it happened now, at the latest blocks' information, noise and
window scales and clipping (:meth:`ChangeDetector._rotation_to_alarm`), per camera axis too; ``inf`` where no
jump can raise the statistic to the threshold.  On Gaussian blocks a jump of twice it is found within the horizon
in every trial, one of half of it in none (tests).

**Where a block is clipped** (``glr_clip``).  Clipping every block at ``glr_cap · h`` (``block``, the rule before
``window``) caps a window's ``G_m`` for a shift common to its blocks at about ``glr_cap · h · m / f_m``: once the
window scale ``f_m`` of correlated blocks exceeds ``m · glr_cap`` (2 for 4 blocks), no jump of any size can raise
an alarm.  That happened in the parking lot: on decalibration seed 3004 the block clip was blind on every axis
in every block (``ĉ`` 11.7, before the object biases), and jumps of 5° planted there were not found.  The window
clip bounds one block's share of ``G_m`` by ``glr_cap · h`` whatever ``f_m``, and a common shift stays visible.
Its price: on the street-like synthetic stream of the tests it raises 2 alarms in 10 minutes where the block clip
raises none (none either with the stream's object biases given).

What the test reaches on the real chain (``pipelines/bench_online.py``, its docstring has the commands), with the
shipped discriminator and point model, the matcher's track continuation and its minimum box score (in brackets:
the pairs before the minimum box score; before the continuation threshold; then, without object biases, the test
before them):

* 10 stable street minutes (seed 2101): no false alarm in 577.5 s tested (none; none; none), none against a
  nominal either; jumps planted into those pairs are found within 10 s in 32 (34; 35; 25) of 106 trials at 0.5°,
  106 (106; 105; 106) at 1°, 106 at 2°; the test could flag a 0.46° rotation about camera x or y there (median over
  blocks; x 0.39°, y 0.46°, roll 1.17°), and a jump that size is found in a third of the trials;
* eight stable parking-lot minutes (seeds 0–7, 4.6 min tested): 1 false alarm (1; 1; 1, on the same seed); jumps
  planted 35 s into them (radar yaw and pitch, 16 trials) are found within 10 s in 2 (2; 2; 1) at 0.5°, 8 (8; 7;
  6) at 1°, 14 (14; 14; 12) at 2°, 16 (16; 16; 14) at 3°, and no trial alarmed before its jump (0; 0; 2); the
  test could flag 0.6–1.4° about camera x or y there (median over blocks, per seed);
* parking-lot decalibration seeds 3004–3008 (a 0.5° jump at 35 s in five directions): none found (none; none;
  none).  The test could flag 0.6–1.1° about camera x, 0.9–2.3° about y there.  A 0.5° jump is below what 10 s of these
  pairs hold: a 2.5 s block's rotation scatters by 0.3–1.7° about the truth (box centre ≠ scattering centre,
  radar elevation noise), and a parking-lot minute's two moving objects — a person and a car, whose offsets wander
  as the car turns and the person walks — make that scatter theirs.  Per-track debiasing (``track_debias``) and
  weighting each track by its own scatter did not change that on seed 3004 (the only long-lived track, a parked
  car the image border cuts, moves by 6.5 px at the jump against 3–4 px of block-to-block wander: about 3σ over
  four blocks, short of the threshold).

Reference ``running``: the coordinate-wise median of the first ``reference_blocks`` blocks and then of the
in-control blocks since the last alarm — robust to a wild block that claims a
small covariance — with the pooled covariance ``(π/2) (Σ Σ_k⁻¹)⁻¹``; after an alarm it restarts from the
blocks that start after the alarm.  Reference
``nominal``: a given extrinsic (e.g. the log's /tf_static), taken as exact (``Σ_ref = 0``) unless a covariance
is given; ``ĉ`` comes from the first ``reference_blocks`` blocks' scatter about their own mean (those blocks
are then tested in turn), the statistic is not reset, and an alarm is raised once per excursion above the
threshold.

``decalibrated`` stays true from the first alarm on (the sensors are no longer where they were first found).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import CalibrationError, InputError
from radlog.geometry.pnp import (
    ExtrinsicSolution,
    ObjectBiases,
    PairSigmas,
    SolverConfig,
    object_bias_arrays,
    object_offset_pixels,
    shared_offset_meat,
    solve_extrinsic,
)
from radlog.geometry.projection import (
    CameraModel,
    HasIntrinsics,
    as_camera_model,
    project_radar_points,
    projection_jacobians,
)
from radlog.geometry.radar_noise import (
    radar_point_covariance,
    spherical_covariance_to_cartesian,
    spherical_from_cartesian,
)
from radlog.geometry.se3 import matrix_to_rotvec, rotvec_to_matrix

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

Reference = Literal["running", "nominal"]
TestKind = Literal["rotation", "pose"]
Statistic = Literal["glr", "cusum"]

#: GLR window scales f_m: the weight (in windows) of the prior f_m = 1 they are shrunk towards.
_WINDOW_SCALE_PRIOR = 10.0

#: GLR window scales f_m: the latest this many in-control windows of each length set them.
_WINDOW_HISTORY = 120

#: The least noise scale ĉ of blocks whose covariance carries their objects' offsets (OnlineConfig.scale_floor).
OBJECT_BIAS_SCALE_FLOOR = 0.3

#: Median of the χ² distribution with 1 degree of freedom.
_CHI2_1_MEDIAN = 0.4549364


@dataclass(frozen=True)
class OnlineConfig:
    """Windowing and change-point test of ``radlog solve --online``."""

    window_s: float = 30.0
    """Length of each solving window (s)."""
    step_s: float = 5.0
    """Advance of the window (s); windows overlap when smaller than ``window_s``."""
    detect_block_s: float | None = None
    """Length of the disjoint blocks the change-point test solves (s); None = half of ``step_s``."""
    detect_all_pairs: bool = True
    """Solve the detection blocks with every pair (``sampling = all``) whatever the windows use: a short block
    has few pairs, and the test needs all the information they hold."""
    reference: Reference = "running"
    """``running``: compare each block with the running estimate; ``nominal``: with a given nominal extrinsic."""
    test: TestKind = "rotation"
    """``rotation``: robust rotation-only block fits, 3-DOF test; ``pose``: free 6-DOF block solves, 6-DOF test."""
    reference_blocks: int = 8
    """The first this many blocks (after the start and after each alarm) form the running reference (and set
    the noise scale ``ĉ``) before the test starts."""
    min_block_pairs: int = 20
    """Blocks with fewer pairs (or, for the rotation fit, inliers) than this are skipped."""
    statistic: Statistic = "glr"
    """``glr``: the windowed generalised likelihood ratio of a persistent shift (module docstring); ``cusum``:
    the clipped CUSUM of the blocks' ``d²``."""
    glr_blocks: int = 4
    """GLR: the longest run of latest blocks tested for a common shift (4 blocks of 2.5 s: 10 s)."""
    glr_threshold: float | None = None
    """GLR: an alarm when ``G_k`` exceeds this (``G`` is χ² with ``dof`` degrees of freedom per window when
    nothing changed); None = 24 for the rotation test (χ²₃ exceeds it with probability 2.5e-5), 31 for
    ``pose`` (χ²₆, the same probability).  The margin real pairs need: on the 10 stable street minutes of
    ``pipelines/bench_online.py`` ``G`` reached 18, on street-like synthetic streams (tests) 22–28."""
    glr_cap: float | None = 0.5
    """GLR: each block's ``d²`` is clipped at this fraction of the threshold (its deviation shrunk along
    itself), so that no single block can raise an alarm.  None = no clipping."""
    glr_clip: Literal["window", "block"] = "window"
    """GLR: where a block's deviation is clipped (:meth:`ChangeDetector._clip_level`).  ``window``: at
    ``glr_cap · h · m · f_m`` in a window of ``m`` blocks, which bounds one block's share of ``G_m`` by
    ``glr_cap · h`` whatever the window's scale; ``block``: at ``glr_cap · h`` in every window (the test before
    ``window``), under which a persistent shift of correlated blocks (window scale ``f_m > m · glr_cap``, as in a
    parking lot whose two or three objects every block shares) saturates ``G`` below the threshold however
    large it is."""
    glr_window_scales: bool = True
    """GLR (with ``self_normalise``): scale each window length's covariance by ``f_m``, how much more the means
    of ``m`` consecutive in-control blocks scatter than independent blocks would (blocks that share objects
    are correlated); False = blocks taken as independent."""
    glr_in_control: float | None = None
    """GLR: a block is in control (it joins the running reference and the noise scale, the track biases learn)
    while ``G_k`` stays at or below this; None = the 95 % point of χ² (7.8 for 3 DOF, 12.6 for 6)."""
    cusum_drift: float = 6.0
    """κ: the CUSUM's allowance subtracted from each ``d²`` (χ²₃ has mean 3, χ²₆ mean 6)."""
    cusum_threshold: float = 12.0
    """h: the CUSUM raises an alarm when it exceeds this."""
    cusum_cap: float | None = 7.0
    """c: one block adds at most this to the CUSUM (``d²`` clipped at ``κ + c``); below ``h`` it takes
    ``⌈h / c⌉`` blocks in a row to raise an alarm.  None = no clipping."""
    self_normalise: bool = True
    """Scale the covariances by ``ĉ`` estimated from the in-control blocks (module docstring)."""
    inflate_by_chi2: bool = True
    """Scale each block's covariance by ``max(1, χ²/dof)`` of its residuals."""
    fit_iterations: int = 10
    """Rotation fit: IRLS iterations at most."""
    track_debias: bool = False
    """Rotation test with track ids (``camera_object_id``): subtract from each pair's pixel its track's bias —
    the residual at the base pose its track had in earlier in-control blocks (memory ``track_memory_s``;
    nothing learns while out of control, for at most ``reference_blocks`` blocks) — so that a block
    measures how the same objects moved in the image, not where a new object's box centre happens to sit;
    pairs of tracks not seen before are left out.  Off by default: on the real chain it starves the test
    (module docstring)."""
    track_memory_s: float = 20.0
    """Memory of the track biases (s): a bias is the pair-weighted mean of its track's block-median residuals,
    each block's weight decaying by ``exp(−block / memory)`` per block."""
    track_min_pairs: int = 15
    """A track's pairs are used once its bias rests on at least this many pairs (exponentially forgotten)."""
    object_biases: bool = True
    """Rotation test, given the pairs' objects and offset spreads (``radlog solve``: camera tracks and the point
    model's ``bias_*``, as the batch covariance uses them; ``--no-object-biases`` drops both): each block's
    covariance carries the offsets its objects' pairs share (:func:`fit_rotation`), so that a block of two near
    objects counts for what their offsets leave, not for a hundred independent pairs (module docstring)."""
    scale_floor: float | None = None
    """The least noise scale ``ĉ_j`` (``self_normalise``); None = 1 for blocks without object biases (each block
    counts for at most what its noise model says), 0.3 for blocks with them (the spreads are those of whole
    objects, and a block's deviation from a reference of the same objects holds less of them: the in-control
    blocks may shrink the scale, to no less than 0.3, a guard against a scale a few blocks set low by chance)."""
    fit_prior_deg: float | None = 2.0
    """Rotation fit: 1σ of a zero-mean Gaussian prior on each block's ``δω`` (deg).  A block of two or three
    objects barely sees the roll about the optical axis; unregularised, that direction wanders by tens of
    degrees and drags the others through the nonlinearity.  None = no prior."""

    base_collinearity_ratio: float | None = 0.005
    """Rotation test, running reference: the collinearity limit of the base solve (the solver's
    ``min_collinearity_ratio``; None = the solver's).  On a street every object sits on one image row and the
    base cannot be solved at the solver's limit; the rotation test needs only a consistent base, not a
    well-determined translation."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.window_s) and self.window_s > 0):
            raise InputError(f"--window must be > 0 s, got {self.window_s}")
        if not (math.isfinite(self.step_s) and self.step_s > 0):
            raise InputError(f"--step must be > 0 s, got {self.step_s}")
        if self.detect_block_s is not None and not (math.isfinite(self.detect_block_s) and self.detect_block_s > 0):
            raise InputError(f"--detect-block must be > 0 s, got {self.detect_block_s}")
        if self.reference not in ("running", "nominal"):
            raise InputError(f"--reference must be 'running' or 'nominal', got '{self.reference}'")
        if self.test not in ("rotation", "pose"):
            raise InputError(f"--online-test must be 'rotation' or 'pose', got '{self.test}'")
        if self.reference_blocks < 2:
            raise InputError(f"reference_blocks must be >= 2, got {self.reference_blocks}")
        if self.min_block_pairs < 4:
            raise InputError(f"min_block_pairs must be >= 4, got {self.min_block_pairs}")
        if not (self.cusum_drift >= 0 and self.cusum_threshold > 0):
            raise InputError("CUSUM drift must be >= 0 and threshold > 0")
        if self.cusum_cap is not None and not (math.isfinite(self.cusum_cap) and self.cusum_cap > 0):
            raise InputError(f"CUSUM cap must be > 0, got {self.cusum_cap}")
        if self.fit_iterations < 1:
            raise InputError(f"fit_iterations must be >= 1, got {self.fit_iterations}")
        if not (math.isfinite(self.track_memory_s) and self.track_memory_s > 0) or self.track_min_pairs < 1:
            raise InputError("track_memory_s must be > 0 and track_min_pairs >= 1")
        if self.scale_floor is not None and not (math.isfinite(self.scale_floor) and self.scale_floor > 0):
            raise InputError(f"scale_floor must be > 0, got {self.scale_floor}")
        if self.fit_prior_deg is not None and not (math.isfinite(self.fit_prior_deg) and self.fit_prior_deg > 0):
            raise InputError(f"fit_prior_deg must be > 0, got {self.fit_prior_deg}")
        if self.base_collinearity_ratio is not None and not (
            math.isfinite(self.base_collinearity_ratio) and self.base_collinearity_ratio >= 0
        ):
            raise InputError(f"base_collinearity_ratio must be >= 0, got {self.base_collinearity_ratio}")
        if self.statistic not in ("glr", "cusum"):
            raise InputError(f"--online-statistic must be 'glr' or 'cusum', got '{self.statistic}'")
        if self.glr_blocks < 1:
            raise InputError(f"glr_blocks must be >= 1, got {self.glr_blocks}")
        if self.glr_threshold is not None and not (math.isfinite(self.glr_threshold) and self.glr_threshold > 0):
            raise InputError(f"GLR threshold must be > 0, got {self.glr_threshold}")
        if self.glr_cap is not None and not (math.isfinite(self.glr_cap) and self.glr_cap > 0):
            raise InputError(f"GLR cap must be > 0, got {self.glr_cap}")
        if self.glr_clip not in ("window", "block"):
            raise InputError(f"--glr-clip must be 'window' or 'block' (glr_clip), got '{self.glr_clip}'")
        if not (math.isfinite(self.glr_level_in_control) and 0 <= self.glr_level_in_control < self.glr_level):
            raise InputError("glr_in_control must be >= 0 and below the GLR threshold")

    @property
    def dof(self) -> int:
        """Degrees of freedom of the tested deviation (3 for ``rotation``, 6 for ``pose``)."""
        return 3 if self.test == "rotation" else 6

    @property
    def glr_level(self) -> float:
        """The GLR alarm threshold in use (``glr_threshold`` or its default for ``dof``)."""
        if self.glr_threshold is not None:
            return self.glr_threshold
        return 24.0 if self.dof == 3 else 31.0

    @property
    def glr_level_in_control(self) -> float:
        """The GLR in-control level in use (``glr_in_control`` or the 95 % point of χ² with ``dof`` DOF)."""
        if self.glr_in_control is not None:
            return self.glr_in_control
        return 7.81 if self.dof == 3 else 12.59

    @property
    def block_s(self) -> float:
        """The detection block length (s)."""
        return self.detect_block_s if self.detect_block_s is not None else 0.5 * self.step_s


class PoseEstimate(NamedTuple):
    """One block's extrinsic for the change-point test."""

    t_ns: int
    """Time of the estimate (the block's last pair, ns)."""
    R_camera_radar: FloatArray
    """Rotation ``[3, 3]``."""
    t_camera_radar_m: FloatArray
    """Translation ``[3]`` (m)."""
    covariance: FloatArray
    """Covariance ``[6, 6]`` of ``(δω [rad], δt [m])``, camera frame, left perturbation (a rotation-only fit has
    zeros in the translation rows and columns: it carries no information on the translation)."""


class ChangeStatus(NamedTuple):
    """The test's state after one block."""

    statistic: float
    """The test statistic after this block: the GLR ``G_k`` or the CUSUM ``S_k`` (0 before a reference exists)."""
    d2: float
    """Normalised squared deviation ``d²_k`` of this block from the reference (NaN without a reference)."""
    deviation_rotation_deg: float
    """Rotation angle between this block and the reference (degrees; NaN without a reference)."""
    deviation_translation_cm: float
    """Translation difference from the reference (cm; NaN without a reference; 0 for rotation-only fits)."""
    alarm: bool
    """True when the test fired at this block."""
    decalibrated: bool
    """True from the first alarm on."""
    change_time_ns: int | None
    """Estimated time of the latest detected change (ns), or None."""
    alarm_time_ns: int | None
    """Time of the estimate (block end) at which the test fired for the latest change (ns), or None."""
    scale: float
    """The largest per-axis noise scale ``ĉ_j`` in use (1 until it is estimated, or without self-normalisation)."""
    detectable_rotation_deg: float = math.nan
    """GLR: the smallest mount rotation (deg) that the test would flag within its horizon (``glr_blocks`` blocks)
    if it happened now, about camera x or y (pitch or yaw of the image: the larger of the two figures) — at the
    information, noise scales, window scales and clipping of the latest ``glr_blocks`` blocks
    (:meth:`ChangeDetector._rotation_to_alarm`); ``inf`` when no jump that size or larger can raise the statistic
    to the threshold (clipping bounds it: the test is blind), NaN until the window is full (and for the CUSUM).
    It tells which jumps a log can show at all."""
    detectable_rotation_axes_deg: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    """The same for a rotation about each camera axis (x right, y down, z forward: pitch, yaw and roll of the
    image; roll, about the optical axis, is the one a few objects see worst)."""


class DetectableSummary(NamedTuple):
    """What a run of the test could see: :attr:`ChangeStatus.detectable_rotation_deg` over some of its states."""

    known: int
    """States where the figure is known (not NaN: the test's window was full), ``inf`` ones included."""
    blind: int
    """Of those, the states where it is ``inf`` (no rotation about camera x or y, of any size, could raise an alarm)."""
    median_deg: float
    """Median over the known states (deg; ``inf`` when most are blind, NaN when none is known)."""
    below_half_degree: int
    """Known states where a 0.5° jump would be flagged (the figure at most 0.5°)."""
    median_axes_deg: tuple[float, float, float] | None
    """Median per camera axis (x, y, z) over the states where all three are known, or None."""


def summarise_detectable(statuses: Sequence[ChangeStatus | None]) -> DetectableSummary:
    """The :class:`DetectableSummary` of ``statuses`` (None entries, blocks or windows without a test, are skipped)."""
    seen = [s for s in statuses if s is not None]
    worst = np.array([s.detectable_rotation_deg for s in seen], dtype=np.float64)
    worst = worst[~np.isnan(worst)]
    axes = np.array([s.detectable_rotation_axes_deg for s in seen], dtype=np.float64).reshape(-1, 3)
    axes = axes[~np.isnan(axes).any(axis=1)]
    median_axes = None
    if axes.size:
        mx, my, mz = (float(v) for v in np.median(axes, axis=0))
        median_axes = (mx, my, mz)
    return DetectableSummary(
        known=int(worst.size),
        blind=int(np.count_nonzero(np.isinf(worst))),
        median_deg=float(np.median(worst)) if worst.size else math.nan,
        below_half_degree=int(np.count_nonzero(worst <= 0.5)),
        median_axes_deg=median_axes,
    )


def pose_deviation(
    R: npt.ArrayLike,  # noqa: N803
    t_m: npt.ArrayLike,
    R_ref: npt.ArrayLike,  # noqa: N803
    t_ref_m: npt.ArrayLike,
) -> FloatArray:
    """``ξ [6] = (log(R · R_refᵀ) [rad], t − t_ref [m])``: the left perturbation taking the reference to (R, t)."""
    r = np.asarray(R, dtype=np.float64)
    rr = np.asarray(R_ref, dtype=np.float64)
    return np.concatenate([matrix_to_rotvec(r @ rr.T), np.asarray(t_m, float) - np.asarray(t_ref_m, float)])


def normalised_deviation_sq(xi: npt.ArrayLike, covariance: npt.ArrayLike) -> float:
    """``ξᵀ Σ⁻¹ ξ`` for a deviation ``ξ [D]`` and covariance ``Σ [D, D]`` (pseudo-inverse if singular)."""
    x = np.asarray(xi, dtype=np.float64)
    c = np.asarray(covariance, dtype=np.float64)
    c = 0.5 * (c + c.T)
    try:
        sol = np.linalg.solve(c, x)
    except np.linalg.LinAlgError:
        sol = np.linalg.pinv(c) @ x
    return float(x @ sol)


def robust_axis_scales(ratios: npt.ArrayLike, iterations: int = 3) -> FloatArray:
    """Per-axis variance scales ``[D]`` from ratios ``x_j² / Σ_jj`` ``[K, D]`` of ``K`` blocks (NaN = no data).

    Starts from the median (``/ median(χ²₁)``), then takes the mean of the ratios winsorised at 9 times the
    current scale (a 3σ clip; ``E[min(χ²₁, 9)] = 0.995``): more efficient than the median on a few dozen
    blocks, and no single wild block moves it by more than ``9 ĉ / K``.  Axes without data get 1.
    """
    r = np.asarray(ratios, dtype=np.float64)
    out = np.ones(r.shape[1])
    for j in range(r.shape[1]):
        col = r[:, j][np.isfinite(r[:, j])]
        if col.size == 0:
            continue
        c = max(float(np.median(col)) / _CHI2_1_MEDIAN, 1e-12)
        for _ in range(iterations):
            c = max(float(np.mean(np.minimum(col, 9.0 * c))) / 0.995, 1e-12)
        out[j] = c
    return out


def _axis_ratios(x: FloatArray, cov: FloatArray) -> FloatArray:
    """``x_j² / Σ_jj`` per axis (NaN where the variance is 0: an axis the block carries no information on)."""
    var = np.diag(cov)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(var > 0, x * x / np.where(var > 0, var, 1.0), np.nan)


def _clipped(x: FloatArray, d2: float, cap: float | None) -> FloatArray:
    """``x`` shrunk along itself to ``d² = cap`` when its ``d2`` exceeds ``cap`` (None: never)."""
    if cap is not None and math.isfinite(d2) and d2 > cap:
        return x * math.sqrt(cap / d2)
    return x


def _pinv_sym(c: FloatArray) -> FloatArray:
    """Inverse of a symmetric PSD matrix (Cholesky), its pseudo-inverse where singular (zero rows: no data)."""
    s = 0.5 * (c + c.T)
    try:
        low_inv = np.linalg.inv(np.linalg.cholesky(s))
        return np.asarray(low_inv.T @ low_inv, dtype=np.float64)
    except np.linalg.LinAlgError:
        return np.asarray(np.linalg.pinv(s, hermitian=True), dtype=np.float64)


@dataclass
class ChangeDetector:
    """Self-normalised change test (windowed GLR or clipped CUSUM) on a sequence of block estimates (module
    docstring)."""

    config: OnlineConfig = field(default_factory=OnlineConfig)
    """Drift, threshold, cap, reference kind, tested degrees of freedom."""
    nominal: PoseEstimate | None = None
    """The nominal extrinsic (for ``reference = nominal``); its covariance may be zeros."""

    def __post_init__(self) -> None:
        if self.config.reference == "nominal" and self.nominal is None:
            raise InputError("the nominal reference needs a nominal extrinsic (a /tf_static in the log, or --nominal)")
        self._s = 0.0
        self._last_zero_ns: int | None = None
        self._decalibrated = False
        self._above = False
        self._alarm_ns: int | None = None
        self._change_ns: int | None = None
        self._wait_until_ns: int | None = None  # running reference: restart after this time
        self._ref_windows: list[PoseEstimate] = []
        self._ref: PoseEstimate | None = None
        self._info_sum = np.zeros((6, 6))
        self._ref_devs: list[FloatArray] = []
        self._calibration: list[PoseEstimate] = []  # nominal reference: the blocks that set ĉ, tested after
        self._history: list[FloatArray] = []  # per-axis x_j² / Σ_jj of the blocks seen in control
        self._scales = np.ones(self.config.dof)
        self._scale_ready = False
        self._window: list[tuple[int, FloatArray, FloatArray, float]] = []  # GLR: (t_ns, x, information, d²)
        self._win_hist: dict[int, list[FloatArray]] = {}  # GLR: window length -> per-axis ratios in control
        self._win_scales: dict[int, FloatArray] = {}  # GLR: window length -> f_m [D]
        self._prev_t_ns: list[int] = []  # GLR: times of the latest tested blocks (one more than the window)
        self._detectable: tuple[float, tuple[float, float, float]] = (math.nan, (math.nan, math.nan, math.nan))
        self.epoch = 0
        """Number of restarts of the running reference (alarms); a caller holding a reference pose refreshes it
        when this changes."""

    # reference ----------------------------------------------------------------------------------------------
    def reference(self) -> PoseEstimate | None:
        """The current reference (None while a running reference is still being formed)."""
        if self.config.reference == "nominal":
            return self.nominal
        if len(self._ref_windows) < self.config.reference_blocks:
            return None
        return self._pooled()

    def collecting(self) -> bool:
        """True while the first blocks (the running reference, or the nominal test's noise scale) are gathered."""
        if self.config.reference == "nominal":
            return not self._scale_ready
        return len(self._ref_windows) < self.config.reference_blocks

    def skips(self, window_start_ns: int | None) -> bool:
        """True when a block starting at ``window_start_ns`` would be ignored (it may straddle the last change)."""
        return self._wait_until_ns is not None and window_start_ns is not None and window_start_ns < self._wait_until_ns

    @property
    def statistic(self) -> float:
        """The statistic now: the GLR ``G`` or the CUSUM ``S``."""
        return self._s

    @property
    def in_control(self) -> bool:
        """True while nothing suggests a change (CUSUM at 0, GLR at or below ``glr_in_control``)."""
        if self.config.statistic == "glr":
            return self._s <= self.config.glr_level_in_control
        return self._s == 0.0

    @property
    def scale(self) -> float:
        """The largest per-axis noise scale ``ĉ_j`` in use."""
        return float(self._scales.max())

    @property
    def scales(self) -> FloatArray:
        """The per-axis noise scales ``ĉ_j`` ``[D]`` (camera-frame rotation axes, then translation axes)."""
        return self._scales.copy()

    def _pooled(self) -> PoseEstimate:
        if self._ref is None:
            base = self._ref_windows[0]
            # the centre is the coordinate-wise median of the blocks (one overconfident wild block must not drag
            # it: an information-weighted mean follows whichever block claims the smallest covariance); its
            # covariance the pooled one, times π/2 (the median's efficiency)
            cov = _pinv_sym(self._info_sum) * (math.pi / 2.0)
            mean = np.median(np.stack(self._ref_devs), axis=0)
            r = rotvec_to_matrix(mean[:3]) @ base.R_camera_radar
            t = base.t_camera_radar_m + mean[3:]
            self._ref = PoseEstimate(self._ref_windows[-1].t_ns, r, t, cov)
        return self._ref

    def _add_reference(self, est: PoseEstimate) -> None:
        """Pool ``est`` into the running reference (in the tangent space of the first one)."""
        if not self._ref_windows:
            self._info_sum = np.zeros((6, 6))
            self._ref_devs = []
        self._ref_windows.append(est)
        base = self._ref_windows[0]
        self._info_sum = self._info_sum + _pinv_sym(est.covariance)
        self._ref_devs.append(
            pose_deviation(est.R_camera_radar, est.t_camera_radar_m, base.R_camera_radar, base.t_camera_radar_m)
        )
        self._ref = None

    # the statistic -------------------------------------------------------------------------------------------
    def _deviation(self, est: PoseEstimate, ref: PoseEstimate) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(tested deviation [D], its covariance [D, D] at scale 1, the full ξ [6])."""
        xi = pose_deviation(est.R_camera_radar, est.t_camera_radar_m, ref.R_camera_radar, ref.t_camera_radar_m)
        d = self.config.dof
        cov = (np.asarray(est.covariance) + np.asarray(ref.covariance))[:d, :d]
        return xi[:d], cov, xi

    def _set_scale_from(self, blocks: list[PoseEstimate]) -> None:
        """ĉ from the scatter of ``blocks`` about their coordinate-wise median (leave-one-out corrected)."""
        d = self.config.dof
        infos = [_pinv_sym(np.asarray(b.covariance)[:d, :d]) for b in blocks]
        base = blocks[0]
        devs = [
            pose_deviation(b.R_camera_radar, b.t_camera_radar_m, base.R_camera_radar, base.t_camera_radar_m)[:d]
            for b in blocks
        ]
        info_sum = np.sum(infos, axis=0)
        mean = np.median(np.stack(devs), axis=0) if info_sum.any() else np.zeros(d)
        n = len(blocks)
        for b, x in zip(blocks, devs, strict=True):
            self._history.append(_axis_ratios(x - mean, np.asarray(b.covariance)[:d, :d]) * n / (n - 1))
        self._update_scale()
        self._scale_ready = True
        if self.config.statistic == "glr" and self.config.self_normalise and self.config.glr_window_scales:
            # the windows of consecutive blocks about the same centre set the first window scales f_m
            root = np.sqrt(self._scales)
            scaled = [_pinv_sym(np.asarray(b.covariance)[:d, :d] * np.outer(root, root)) for b in blocks]
            for m in range(2, min(self.config.glr_blocks, n - 1) + 1):
                for i in range(n - m + 1):
                    a = np.sum(scaled[i : i + m], axis=0)
                    v = np.sum([ik @ (x - mean) for ik, x in zip(scaled[i : i + m], devs[i : i + m], strict=True)], 0)
                    z = _pinv_sym(a) @ v
                    self._win_hist.setdefault(m, []).append(_axis_ratios(z, _pinv_sym(a)) * n / (n - m))
            self._update_window_scales()

    def _update_window_scales(self) -> None:
        """``f_m [D]`` (≥ 1) for each window length with history: how much more the window means scatter than
        independent blocks would (blocks that share objects are correlated)."""
        for m, hist in self._win_hist.items():
            if len(hist) >= 3:
                # shrunk towards 1 by _WINDOW_SCALE_PRIOR pseudo-windows: overlapping windows are few independent
                # samples, and a scale blown up by chance would blind the test to a real shift
                n = len(hist)
                f = np.maximum(1.0, robust_axis_scales(np.stack(hist)))
                self._win_scales[m] = (n * f + _WINDOW_SCALE_PRIOR) / (n + _WINDOW_SCALE_PRIOR)

    def _update_scale(self) -> None:
        if not self.config.self_normalise or not self._history:
            self._scales = np.ones(self.config.dof)
            return
        floor = 1.0 if self.config.scale_floor is None else self.config.scale_floor
        self._scales = np.maximum(floor, robust_axis_scales(np.stack(self._history)))

    def update(self, est: PoseEstimate, window_start_ns: int | None = None) -> ChangeStatus:
        """Feed one block's estimate (in time order); ``window_start_ns`` (the block's start) lets a running
        reference restart after an alarm with the blocks that start after the alarm."""
        cfg = self.config
        if self._wait_until_ns is not None:
            if window_start_ns is None or window_start_ns >= self._wait_until_ns:
                self._wait_until_ns = None
            else:  # this block may straddle the change: neither compared nor used as reference
                return self._status(math.nan, math.nan, math.nan, alarm=False)
        if cfg.reference == "running" and len(self._ref_windows) < cfg.reference_blocks:
            self._add_reference(est)
            self._last_zero_ns = est.t_ns
            if len(self._ref_windows) == cfg.reference_blocks:
                self._set_scale_from(self._ref_windows)
            return self._status(math.nan, math.nan, math.nan, alarm=False)
        if cfg.reference == "nominal" and not self._scale_ready:
            self._calibration.append(est)
            if len(self._calibration) < cfg.reference_blocks:
                return self._status(math.nan, math.nan, math.nan, alarm=False)
            self._set_scale_from(self._calibration)
            statuses = [self._test(b) for b in self._calibration]
            self._calibration = []
            alarm = any(s.alarm for s in statuses)
            return statuses[-1]._replace(alarm=alarm)
        return self._test(est)

    def _glr(self, est: PoseEstimate, ref: PoseEstimate, x: FloatArray, root: FloatArray) -> tuple[float, int]:
        """Push the block into the GLR window; ``(G, m)``: the largest statistic over the latest ``m`` blocks.

        ``G_m = zᵀ (F_m (A⁻¹ + Σ_ref) F_m)⁻¹ z`` with ``z = A⁻¹ v``, ``A = Σ I_k``, ``v = Σ I_k x_k`` over the
        window (``I_k`` the scaled information of block ``k``, ``x_k`` its deviation clipped at
        :meth:`_clip_level`): the
        likelihood ratio of a common shift in those blocks, the reference's own error shared by all of them;
        ``F_m = diag(√f_m)`` the window's own self-normalisation (blocks that share objects are correlated, and
        their mean scatters more than ``A⁻¹`` says), from the windows seen in control.
        """
        cfg = self.config
        d = cfg.dof
        scale = np.outer(root, root)
        cov_k = np.asarray(est.covariance)[:d, :d] * scale
        cov_ref = np.asarray(ref.covariance)[:d, :d] * scale
        d2 = normalised_deviation_sq(x, cov_k + cov_ref)
        self._window.append((est.t_ns, x, _pinv_sym(cov_k), d2))
        del self._window[: -cfg.glr_blocks]
        best, best_m = 0.0, 1
        a = np.zeros((d, d))
        learn = self.in_control and cfg.self_normalise and cfg.glr_window_scales
        latest = list(reversed(self._window))
        for m in range(1, len(latest) + 1):
            a = a + latest[m - 1][2]
            f2 = self._window_scale(m)
            cap = self._clip_level(m, f2)
            v = np.zeros(d)
            for _t, xk, ik, d2k in latest[:m]:
                v = v + ik @ _clipped(xk, d2k, cap)
            a_inv = _pinv_sym(a)
            cov_z = a_inv + cov_ref
            z = a_inv @ v
            if m >= 2 and learn:
                hist = self._win_hist.setdefault(m, [])
                hist.append(_axis_ratios(z, cov_z))
                del hist[:-_WINDOW_HISTORY]
            f = np.sqrt(f2)
            g = normalised_deviation_sq(z, cov_z * np.outer(f, f))
            if g > best:
                best, best_m = g, m
        if learn:
            self._update_window_scales()
        self._detectable = self._detectable_now(cov_ref)
        return best, best_m

    def _window_scale(self, m: int) -> FloatArray:
        """``f_m [D]``, the window scales of a window of ``m`` blocks (1 for one block, or before they are learnt)."""
        d = self.config.dof
        return self._win_scales.get(m, np.ones(d)) if m >= 2 else np.ones(d)

    def _clip_level(self, m: int, window_scales: FloatArray) -> float | None:
        """The ``d²`` at which a block's deviation is clipped in a window of ``m`` blocks (None: no clipping).

        ``glr_clip = "window"``: ``glr_cap · h · m · max_j f_m,j``.  One wild block among ``m`` raises ``G_m`` by
        about ``d²_k / (m f_m)``, so this bounds it at ``glr_cap · h`` in every window, while a shift common to
        the ``m`` blocks still reaches ``glr_cap · h · m²``.  ``"block"``: ``glr_cap · h`` for every window (a
        shift common to correlated blocks, ``f_m > m · glr_cap``, can then never raise an alarm however large).
        """
        cfg = self.config
        if cfg.glr_cap is None:
            return None
        base = cfg.glr_cap * cfg.glr_level
        if cfg.glr_clip == "block":
            return base
        return base * m * float(np.max(window_scales))

    def _detectable_now(self, cov_ref: FloatArray) -> tuple[float, tuple[float, float, float]]:
        """``(the larger of pitch and yaw, per camera axis)``: :meth:`_rotation_to_alarm` for the latest blocks (deg).

        A jump that lasts ``glr_blocks`` blocks is tested by the windows of its latest 1 … ``glr_blocks`` blocks;
        it is found when any of them fires, so each axis's figure is the smallest over the window lengths."""
        cfg = self.config
        nan3 = (math.nan, math.nan, math.nan)
        if len(self._window) < cfg.glr_blocks:
            return math.nan, nan3
        d = cfg.dof
        infos = [ik for _t, _x, ik, _d2 in self._window]
        precisions = [_pinv_sym(_pinv_sym(ik) + cov_ref) for ik in infos]  # (Σ_k + Σ_ref)⁻¹: a block's d² per δ²
        windows = []
        for m in range(1, cfg.glr_blocks + 1):
            f2 = self._window_scale(m)
            a_inv = _pinv_sym(np.sum(infos[-m:], axis=0))
            c_inv = _pinv_sym((a_inv + cov_ref) * np.outer(np.sqrt(f2), np.sqrt(f2)))
            windows.append((infos[-m:], precisions[-m:], a_inv, c_inv, self._clip_level(m, f2)))
        x, y, z = (min(self._rotation_to_alarm(np.eye(d)[j], *w) for w in windows) for j in range(3))
        return max(x, y), (x, y, z)

    def _rotation_to_alarm(
        self,
        direction: FloatArray,
        infos: list[FloatArray],
        precisions: list[FloatArray],
        a_inv: FloatArray,
        c_inv: FloatArray,
        cap: float | None,
    ) -> float:
        """The smallest rotation (deg) along ``direction [D]`` (a unit rotation axis, zero translation part) that,
        present in every block of a window with the blocks' scaled information ``infos`` (``[D, D]`` each, summed:
        ``A``, ``a_inv`` its inverse), would raise the window's GLR to the threshold: ``G(δ) = zᵀ C⁻¹ z``
        (``c_inv``) with ``z = A⁻¹ Σ I_k x_k``, each block's ``x_k = δ u`` clipped as :meth:`_glr` clips it: at
        ``cap`` (:meth:`_clip_level`) on its ``d²_k = δ² uᵀ P_k u`` (``precisions``: ``P_k = (Σ_k + Σ_ref)⁻¹``).
        Without clipping, ``δ = √(h / uᵀ C⁻¹ u)``; with it, G saturates, and a direction whose saturated G stays
        below the threshold gives ``inf``.  The blocks of a future jump are taken to be as informative as these."""
        h = self.config.glr_level
        u = np.asarray(direction, dtype=np.float64)
        per_block = [float(u @ pk @ u) for pk in precisions]  # d²_k per unit δ²

        def g(delta: float) -> float:
            v = np.zeros(u.size)
            for ik, s_k in zip(infos, per_block, strict=True):
                v = v + ik @ _clipped(delta * u, s_k * delta * delta, cap)
            z = a_inv @ v
            return float(z @ c_inv @ z)

        quad = float(u @ c_inv @ u)
        if not (quad > 0 and math.isfinite(quad)):
            return math.inf
        hi = math.sqrt(h / quad)  # the unclipped answer is a lower bound (clipping only lowers G)
        if g(hi) >= h * (1 - 1e-9):
            return math.degrees(hi)
        top = math.radians(90.0)
        if g(top) < h:
            return math.inf
        lo, hi = hi, top
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if g(mid) >= h else (mid, hi)
        return math.degrees(hi)

    def _test(self, est: PoseEstimate) -> ChangeStatus:
        cfg = self.config
        ref = self.reference()
        if ref is None:  # unreachable: nominal is checked at construction, running is formed before the test
            raise InputError("change-point test without a reference")
        if cfg.statistic == "glr":
            return self._test_glr(est, ref)
        x, cov, d2, rot_deg, trans_cm = self._measure(est, ref)
        if self._s == 0.0 and math.isfinite(d2):
            self._history.append(_axis_ratios(x, cov))
            self._update_scale()
        inc = d2 if cfg.cusum_cap is None else min(d2, cfg.cusum_drift + cfg.cusum_cap)
        self._s = max(0.0, self._s + inc - cfg.cusum_drift)
        above = self._s > cfg.cusum_threshold
        alarm = above and not self._above
        if self._s == 0.0:
            self._last_zero_ns = est.t_ns
            if cfg.reference == "running":
                self._add_reference(est)
        if not alarm:
            if cfg.reference == "nominal":
                self._above = above
            return self._status(d2, rot_deg, trans_cm, alarm=False)
        self._decalibrated = True
        self._change_ns = self._last_zero_ns if self._last_zero_ns is not None else est.t_ns
        self._alarm_ns = est.t_ns
        status = self._status(d2, rot_deg, trans_cm, alarm=True)
        if cfg.reference == "running":
            self._restart(est.t_ns)
        else:  # the nominal stays: one alarm per excursion of S above the threshold
            self._above = True
        return status

    def _test_glr(self, est: PoseEstimate, ref: PoseEstimate) -> ChangeStatus:
        cfg = self.config
        x, cov, d2, rot_deg, trans_cm = self._measure(est, ref)
        if self.in_control and math.isfinite(d2):
            self._history.append(_axis_ratios(x, cov))
            self._update_scale()
            root = np.sqrt(self._scales)
            d2 = normalised_deviation_sq(x, cov * np.outer(root, root))  # at the scales this block updated
        self._s, m = self._glr(est, ref, x, np.sqrt(self._scales))
        self._prev_t_ns.append(est.t_ns)
        del self._prev_t_ns[: -(cfg.glr_blocks + 1)]
        above = self._s > cfg.glr_level
        alarm = above and not self._above
        if self.in_control:
            self._last_zero_ns = est.t_ns
            if cfg.reference == "running":
                self._add_reference(est)
        self._above = above
        if not alarm:
            return self._status(d2, rot_deg, trans_cm, alarm=False)
        self._decalibrated = True
        # the change: before the first block of the window that fired
        first = len(self._prev_t_ns) - 1 - m
        if first >= 0:
            self._change_ns = self._prev_t_ns[first]
        else:  # the window reaches back to the first tested block: the change is at or before it
            self._change_ns = self._last_zero_ns if self._last_zero_ns is not None else self._window[-m][0]
        self._alarm_ns = est.t_ns
        status = self._status(d2, rot_deg, trans_cm, alarm=True)
        if cfg.reference == "running":
            self._restart(est.t_ns)
        return status

    def _measure(self, est: PoseEstimate, ref: PoseEstimate) -> tuple[FloatArray, FloatArray, float, float, float]:
        """``(x, Σ, d², rotation °, translation cm)`` of a block against the reference: its deviation and
        covariance (:meth:`_deviation`), ``d²`` at the current noise scales, and the size of the deviation."""
        x, cov, xi = self._deviation(est, ref)
        root = np.sqrt(self._scales)
        d2 = normalised_deviation_sq(x, cov * np.outer(root, root))
        return x, cov, d2, math.degrees(float(np.linalg.norm(xi[:3]))), 100.0 * float(np.linalg.norm(xi[3:]))

    def _restart(self, alarm_ns: int) -> None:
        """Running reference, after an alarm: a new reference (and a fresh statistic) from the blocks after it."""
        self._s = 0.0
        self._above = False
        self._ref_windows = []
        self._ref = None
        self._window = []  # the GLR's (empty for the CUSUM)
        self._prev_t_ns = []
        self._detectable = (math.nan, (math.nan, math.nan, math.nan))
        self._wait_until_ns = alarm_ns  # blocks up to the alarm may mix the old and the new mount
        self._last_zero_ns = None
        self.epoch += 1

    def _status(self, d2: float, rot_deg: float, trans_cm: float, *, alarm: bool) -> ChangeStatus:
        worst, axes = self._detectable
        return ChangeStatus(
            self._s,
            d2,
            rot_deg,
            trans_cm,
            alarm,
            self._decalibrated,
            self._change_ns,
            self._alarm_ns,
            self.scale,
            worst,
            axes,
        )


# ------------------------------------------------------------------------------------------------------------
# rotation-only block fit


class RotationFit(NamedTuple):
    """A robust rotation-only fit of one block against a base pose."""

    delta_rotvec_rad: FloatArray
    """``δω [3]`` (rad, camera frame): the fitted rotation is ``exp([δω]×) · R_base``."""
    covariance: FloatArray
    """``[3, 3]`` covariance of ``δω`` (rad²), inflated by ``max(1, χ²/dof)`` when asked."""
    inliers: IntArray
    """Row indices of the pairs within the gate at the fit."""
    chi2_per_dof: float
    """χ²/dof of the inliers' whitened residuals."""


def fit_rotation(
    points_radar: npt.ArrayLike,
    uv_px: npt.ArrayLike,
    intrinsics: HasIntrinsics | CameraModel,
    R_base: npt.ArrayLike,  # noqa: N803
    t_base_m: npt.ArrayLike,
    solver: SolverConfig,
    *,
    min_inliers: int = 6,
    iterations: int = 10,
    inflate_by_chi2: bool = True,
    prior_sigma_rad: float | None = None,
    sigmas: npt.ArrayLike | None = None,
    object_biases: ObjectBiases | None = None,
) -> RotationFit:
    """Fit the rotation ``exp([δω]×) · R_base`` to radar points ``[N, 3]`` (m; z NaN = no elevation, taken at 0
    with the solver's no-elevation prior as its error) and pixels ``uv_px [N, 2]``, translation fixed at
    ``t_base_m [3]``.

    Residuals are whitened by ``Σ_i = σ_px² I + J_i Σ_radar,i J_iᵀ`` (the solver's noise model), weighted by a
    Cauchy loss of scale ``solver.robust_scale`` and gated at ``solver.inlier_threshold_sigma`` (IRLS from
    ``δω = 0``).  With ``prior_sigma_rad``, a zero-mean Gaussian prior of that 1σ (rad) on each component of
    ``δω`` regularises the poorly seen directions; the covariance is then the estimator's own,
    ``(H + P)⁻¹ H (H + P)⁻¹`` (``H`` the inliers' information, ``P = I / σ²``), what ``δω`` scatters by when
    nothing changed.  ``sigmas [N, 5]`` (range m, azimuth rad, elevation rad, u px, v px; NaN = the solver's
    model), the pairs table's ``sigma_*`` columns, weight each pair by its own errors, as the batch solver does.
    ``object_biases`` (one entry per pair) add to the covariance the offsets the pairs of one object share, as in
    the batch solve (:class:`~radlog.geometry.pnp.ObjectBiases`): ``(H + P)⁻¹ (H + Σ_k B_k B_kᵀ) (H + P)⁻¹``,
    ``B_k [3, 5]`` the response of the normal equations to object ``k``'s five offsets (1σ each) — a block of
    two near objects then holds what their offsets leave, not what its hundred pairs would as independent ones.
    Raises :class:`CalibrationError` with fewer than ``min_inliers`` inliers or a singular fit.
    """
    p = np.asarray(points_radar, dtype=np.float64).reshape(-1, 3).copy()
    uv = np.asarray(uv_px, dtype=np.float64).reshape(-1, 2)
    r_base = np.asarray(R_base, dtype=np.float64)
    t_base = np.asarray(t_base_m, dtype=np.float64)
    cam = as_camera_model(intrinsics)
    sig = None if sigmas is None else np.asarray(sigmas, dtype=np.float64).reshape(-1, 5)
    if sig is not None and sig.shape[0] != p.shape[0]:
        raise InputError(f"sigmas must have shape [{p.shape[0]}, 5], got {list(sig.shape)}")
    bias_arrays = object_bias_arrays(object_biases, p.shape[0])  # (group [N], σ [N, 5]), checked
    pix_var = np.full((p.shape[0], 2), solver.pixel_sigma_px**2)
    if sig is not None:
        pix_var = np.where(np.isfinite(sig[:, 3:5]) & (sig[:, 3:5] > 0), sig[:, 3:5], solver.pixel_sigma_px) ** 2
    cov_r = None
    if solver.radar_noise is not None:
        if sig is None:
            cov_r = radar_point_covariance(
                p, solver.radar_noise, no_elevation_sigma_rad=solver.no_elevation_prior_sigma_rad
            )
        else:
            noise = solver.radar_noise
            rng_m, az, el = spherical_from_cartesian(p)
            no_el = np.isnan(el)

            def pick(col: int, default: float) -> FloatArray:
                v = sig[:, col]
                return np.where(np.isfinite(v) & (v > 0), v, default)

            sig_el = np.where(no_el, solver.no_elevation_prior_sigma_rad, pick(2, noise.sigma_elevation_rad))
            cov_r = spherical_covariance_to_cartesian(
                rng_m,
                az,
                np.where(no_el, 0.0, el),
                pick(0, noise.sigma_range_m),
                pick(1, noise.sigma_azimuth_rad),
                sig_el,
            )
    has_el = np.isfinite(p[:, 2])
    p[:, 2] = np.where(np.isnan(p[:, 2]), 0.0, p[:, 2])
    if solver.radar_noise is None:
        gate2 = (solver.inlier_threshold_px / solver.pixel_sigma_px) ** 2
    else:
        gate2 = solver.inlier_threshold_sigma**2
    k2 = solver.robust_scale**2
    prior = np.zeros((3, 3)) if prior_sigma_rad is None else np.eye(3) / prior_sigma_rad**2
    omega = np.zeros(3)

    def linearise(om: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Whitened residuals [N, 2], Jacobians [N, 2, 3], squared norms [N] (inf where the point does not project),
        whitening [N, 2, 2], ∂uv/∂p [N, 2, 3]."""
        pj = projection_jacobians(p, rotvec_to_matrix(om) @ r_base, t_base, cam)
        sigma = np.zeros((p.shape[0], 2, 2))
        sigma[:, 0, 0] = pix_var[:, 0]
        sigma[:, 1, 1] = pix_var[:, 1]
        if cov_r is not None:
            sigma += np.einsum("nij,njk,nlk->nil", pj.d_uv_d_point_radar, cov_r, pj.d_uv_d_point_radar)
        ok = np.all(np.isfinite(sigma), axis=(1, 2)) & np.all(np.isfinite(pj.uv_px), axis=1) & (pj.depth_m > 0)
        sigma[~ok] = np.eye(2)
        w = np.linalg.inv(np.linalg.cholesky(sigma))
        e = np.einsum("nij,nj->ni", w, np.where(ok[:, None], uv - pj.uv_px, 0.0))
        a = np.einsum("nij,njk->nik", w, pj.d_uv_d_pose[:, :, :3])
        a[~ok] = 0.0
        s2 = np.where(ok, np.sum(e * e, axis=1), np.inf)
        return e, a, s2, w, pj.d_uv_d_point_radar

    for it in range(iterations):
        e, a, s2, _w, _d = linearise(omega)
        wts = 1.0 / (1.0 + s2 / k2)
        if it > 0:
            wts = np.where(s2 <= gate2, wts, 0.0)
        wts = np.where(np.isfinite(s2), wts, 0.0)
        h = np.einsum("n,nki,nkj->ij", wts, a, a) + prior
        g = np.einsum("n,nki,nk->i", wts, a, e) - prior @ omega
        try:
            step = np.linalg.solve(h, g)
        except np.linalg.LinAlgError as err:
            raise CalibrationError(f"rotation fit is singular on {p.shape[0]} pairs") from err
        omega = matrix_to_rotvec(rotvec_to_matrix(step) @ rotvec_to_matrix(omega))
        if float(np.linalg.norm(step)) < 1e-9:
            break
    e, a, s2, w_final, d_uv_d_p = linearise(omega)  # the covariance's rows are inliers: points that project
    inl = np.flatnonzero(s2 <= gate2).astype(np.int64)
    if inl.size < max(min_inliers, 2):
        raise CalibrationError(f"rotation fit: only {inl.size} of {p.shape[0]} pairs within the gate")
    h = np.einsum("nki,nkj->ij", a[inl], a[inl])
    try:
        h_inv = np.linalg.inv(h + prior)
    except np.linalg.LinAlgError as err:
        raise CalibrationError(f"rotation fit is singular on {inl.size} inliers") from err
    meat = h
    if bias_arrays is not None:
        meat = h + _object_bias_meat(*bias_arrays, inl, p, has_el, a, w_final, d_uv_d_p)
    cov = h_inv @ meat @ h_inv
    chi2 = float(np.sum(s2[inl])) / max(2 * inl.size - 3, 1)
    if inflate_by_chi2:
        cov = cov * max(1.0, chi2)
    return RotationFit(omega, np.asarray(cov, dtype=np.float64), inl, chi2)


def _object_bias_meat(
    group: npt.NDArray[np.int64],
    sigma: FloatArray,
    inl: IntArray,
    points_radar: FloatArray,
    has_elevation: npt.NDArray[np.bool_],
    a: FloatArray,
    whiten: FloatArray,
    d_uv_d_point: FloatArray,
) -> FloatArray:
    """``Σ_k B_k B_kᵀ [3, 3]`` over the objects of the inliers ``inl``: ``B_k = Σ_{i∈k} a_iᵀ W_i ∂uv_i σ_i`` for
    the five offsets (radar point along the horizontal line of sight, across it, up — m, radar frame — and the
    pixel along u and v; ``group [N]``, ``sigma [N, 5]`` from :func:`~radlog.geometry.pnp.object_bias_arrays`),
    ``a_i`` the whitened Jacobian, ``W_i`` the whitening; a negative group is an object of its own; a row without
    elevation has no height offset (its height is free)."""
    sig = sigma[inl].copy()
    sig[~has_elevation[inl], 2] = 0.0
    p = points_radar[inl]
    d_uv = object_offset_pixels(d_uv_d_point[inl], np.arctan2(p[:, 0], p[:, 1]))  # [n, 5, 2]
    de = np.einsum("nij,ndj->ndi", whiten[inl], d_uv) * sig[:, :, None]  # whitened, per 1σ
    response = np.einsum("nig,ndi->ndg", a[inl], de)  # [n, 5, 3]
    return shared_offset_meat(response, group[inl])


# ------------------------------------------------------------------------------------------------------------
# windows


def window_bounds(t_ns: npt.ArrayLike, window_s: float, step_s: float) -> list[tuple[int, int]]:
    """``[(start_ns, end_ns), …]`` half-open windows ``[start, end)`` over the span of ``t_ns [N]`` (ns).

    The first window starts at the first time; windows advance by ``step_s`` until one reaches past the last
    time.  A span shorter than the window gives one window covering all rows.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    if t.size == 0:
        return []
    t0, t1 = int(t.min()), int(t.max())
    win, step = round(window_s * 1e9), round(step_s * 1e9)
    if win <= 0 or step <= 0:
        raise InputError("window and step must be > 0")
    out: list[tuple[int, int]] = []
    start = t0
    while True:
        end = start + win
        out.append((start, end))
        if end > t1:
            break
        start += step
    return out


class WindowResult(NamedTuple):
    """One window of :func:`solve_windows`."""

    start_ns: int
    """Window start (ns, inclusive)."""
    end_ns: int
    """Window end (ns, exclusive)."""
    rows: IntArray
    """Row indices into the input of the pairs in the window."""
    solution: ExtrinsicSolution | None
    """The window's estimate (indices inside it are local to ``rows``), or None when it failed."""
    error: str | None
    """Why the window has no estimate."""
    change: ChangeStatus | None
    """The change-point test after the detection blocks ending in this window (None before the first block)."""


class BlockResult(NamedTuple):
    """One detection block as the change-point test saw it (for benchmarks and plots)."""

    start_ns: int
    """Block start (ns, inclusive)."""
    end_ns: int
    """Block end (ns, exclusive)."""
    num_pairs: int
    """Pairs in the block."""
    status: ChangeStatus | None
    """The test after this block; None when the block was skipped (too few pairs, no fit, straddling a change)."""


def window_covariance(solution: ExtrinsicSolution, inflate_by_chi2: bool) -> FloatArray:
    """The ``[6, 6]`` pose covariance of a solution, scaled by ``max(1, χ²/dof)`` when asked."""
    cov = np.asarray(solution.uncertainty.covariance, dtype=np.float64)[:6, :6]
    scale = max(1.0, float(solution.uncertainty.chi2_per_dof)) if inflate_by_chi2 else 1.0
    return cov * scale


def detect_changes(
    t_ns: npt.ArrayLike,
    points_radar: npt.ArrayLike,
    uv_px: npt.ArrayLike,
    intrinsics: object,
    solver: SolverConfig,
    online: OnlineConfig,
    *,
    nominal: PoseEstimate | None = None,
    track_ids: npt.ArrayLike | None = None,
    sigmas: npt.ArrayLike | None = None,
    object_biases: ObjectBiases | None = None,
) -> list[BlockResult]:
    """Run the change-point test over the disjoint detection blocks of the pairs (module docstring).

    ``t_ns [N]`` (ns), ``points_radar [N, 3]`` (m, radar frame), ``uv_px [N, 2]`` (px); ``intrinsics`` a
    ``CameraIntrinsics`` or :class:`~radlog.geometry.projection.CameraModel`; ``track_ids [N]`` (int, negative =
    unknown) the object each pair belongs to (the camera track), for ``track_debias``; ``sigmas [N, 5]`` (range m,
    azimuth rad, elevation rad, u px, v px; NaN = the solver's model: the pairs table's ``sigma_*`` columns) weight
    each pair by its own errors in the block fits and solves.  Returns every block in
    time order; a block with too few pairs, no fit, or straddling a detected change has ``status`` None.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    p = np.asarray(points_radar, dtype=np.float64)
    uv = np.asarray(uv_px, dtype=np.float64)
    ids = None if track_ids is None else np.asarray(track_ids, dtype=np.int64)
    sig = None if sigmas is None else np.asarray(sigmas, dtype=np.float64).reshape(-1, 5)
    if sig is not None and sig.shape[0] != t.shape[0]:
        raise InputError(f"sigmas must have shape [{t.shape[0]}, 5], got {list(sig.shape)}")
    debias = online.track_debias and online.test == "rotation" and ids is not None
    block_biases = object_biases if (online.object_biases and online.test == "rotation") else None
    if block_biases is not None and online.scale_floor is None:
        online = replace(online, scale_floor=OBJECT_BIAS_SCALE_FLOOR)
    block_solver = replace(solver, sampling="all") if online.detect_all_pairs else solver
    cam = as_camera_model(intrinsics)  # type: ignore[arg-type]
    detector = ChangeDetector(online, nominal)
    block_s = online.block_s
    decay = math.exp(-block_s / online.track_memory_s)  # forgetting of a track's bias per block
    base: tuple[FloatArray, FloatArray] | None = None  # rotation test: the pose the blocks are fitted about
    base_epoch = -1
    if online.reference == "nominal" and nominal is not None:
        base, base_epoch = (nominal.R_camera_radar, nominal.t_camera_radar_m), 0
    bias_w: dict[int, float] = {}  # track id -> pairs (exponentially forgotten) behind its bias
    bias_sum: dict[int, FloatArray] = {}  # track id -> weighted sum of its block-median residuals (px)

    base_solver = block_solver
    if online.base_collinearity_ratio is not None:
        base_solver = replace(block_solver, min_collinearity_ratio=online.base_collinearity_ratio)

    def full_solve(rows: IntArray, base: bool = False) -> ExtrinsicSolution | None:
        try:
            return solve_extrinsic(
                p[rows],
                uv[rows],
                intrinsics,  # type: ignore[arg-type]
                base_solver if base else block_solver,
                sigmas=None if sig is None else PairSigmas(*(sig[rows, i] for i in range(5))),
            )
        except CalibrationError:
            return None

    def block_estimate(b_start: int, b_rows: IntArray) -> tuple[PoseEstimate | None, IntArray]:
        """The block's estimate and the rows it used (for the track biases)."""
        nonlocal base, base_epoch
        t_end = int(t[b_rows].max())
        if online.test == "pose":
            sol = full_solve(b_rows)
            if sol is None:
                return None, b_rows
            cov6 = window_covariance(sol, online.inflate_by_chi2)
            return PoseEstimate(t_end, sol.R_camera_radar, sol.t_camera_radar_m, cov6), b_rows
        if base is None or base_epoch != detector.epoch:
            # a new running reference: one solve over the pairs of its first blocks
            span_end = b_start + round(online.reference_blocks * block_s * 1e9)
            sol = full_solve(np.flatnonzero((t >= b_start) & (t < span_end)).astype(np.int64), base=True)
            if sol is None:
                return None, b_rows
            base, base_epoch = (sol.R_camera_radar, sol.t_camera_radar_m), detector.epoch
            bias_w.clear()
            bias_sum.clear()
        rows, target = b_rows, uv[b_rows]
        if debias and ids is not None:
            known = np.array([bias_w.get(int(i), 0.0) >= online.track_min_pairs for i in ids[b_rows]], dtype=bool)
            rows = b_rows[known]
            if rows.size < online.min_block_pairs:
                return None, rows
            target = uv[rows] - np.stack([bias_sum[int(i)] / bias_w[int(i)] for i in ids[rows]])
        try:
            fit = fit_rotation(
                p[rows],
                target,
                cam,
                base[0],
                base[1],
                block_solver,
                min_inliers=online.min_block_pairs,
                iterations=online.fit_iterations,
                inflate_by_chi2=online.inflate_by_chi2,
                prior_sigma_rad=None if online.fit_prior_deg is None else math.radians(online.fit_prior_deg),
                sigmas=None if sig is None else sig[rows],
                object_biases=None if block_biases is None else block_biases.select(rows),
            )
        except CalibrationError:
            return None, rows
        cov = np.zeros((6, 6))
        cov[:3, :3] = fit.covariance
        r_fit = rotvec_to_matrix(fit.delta_rotvec_rad) @ base[0]
        return PoseEstimate(t_end, r_fit, np.array(base[1]), cov), rows

    def update_biases(b_rows: IntArray, *, known_too: bool) -> None:
        """Pool the block's residuals at the base pose into its tracks' biases (median per track: bursts of
        mismatches do not drag them); with ``known_too`` False only tracks not yet usable learn (a block the
        test did not check must not move the biases that anchor the comparison)."""
        if ids is None or base is None:
            return
        res = uv[b_rows] - project_radar_points(np.where(np.isnan(p[b_rows]), 0.0, p[b_rows]), *base, cam)
        if known_too:
            for key in list(bias_w):  # forget
                bias_w[key] *= decay
                bias_sum[key] = bias_sum[key] * decay
        for tid in np.unique(ids[b_rows]):
            if tid < 0 or (not known_too and bias_w.get(int(tid), 0.0) >= online.track_min_pairs):
                continue
            sel = (ids[b_rows] == tid) & np.all(np.isfinite(res), axis=1)  # (points behind the camera: NaN)
            n = int(np.count_nonzero(sel))
            if n < 2:
                continue
            med = np.median(res[sel], axis=0)
            key = int(tid)
            bias_w[key] = bias_w.get(key, 0.0) + n
            bias_sum[key] = bias_sum.get(key, np.zeros(2)) + n * med

    out: list[BlockResult] = []
    paused = 0  # blocks in a row with S > 0 (track learning paused)
    for b_start, b_end in window_bounds(t, block_s, block_s):
        b_rows = np.flatnonzero((t >= b_start) & (t < b_end)).astype(np.int64)
        status: ChangeStatus | None = None
        epoch = detector.epoch
        if b_rows.size >= max(online.min_block_pairs, solver.min_points) and not detector.skips(b_start):
            est, _used = block_estimate(b_start, b_rows)
            if est is not None:
                status = detector.update(est, window_start_ns=b_start)
        if debias and detector.epoch == epoch and base is not None and base_epoch == detector.epoch:
            # in control (S = 0 after this block): the block's residuals feed its tracks' biases; a block the
            # test did not check teaches only the tracks that are new.  While S > 0 nothing learns (new tracks
            # would learn a new mount as their bias), for at most reference_blocks blocks in a row.
            paused = 0 if detector.in_control else paused + 1
            if not detector.skips(b_start) and (paused == 0 or paused > online.reference_blocks):
                update_biases(b_rows, known_too=status is not None and math.isfinite(status.d2) and paused == 0)
        out.append(BlockResult(b_start, b_end, int(b_rows.size), status))
    return out


def solve_windows(
    t_ns: npt.ArrayLike,
    points_radar: npt.ArrayLike,
    uv_px: npt.ArrayLike,
    intrinsics: object,
    solver: SolverConfig,
    online: OnlineConfig,
    *,
    nominal: PoseEstimate | None = None,
    velocities_radar_mps: npt.ArrayLike | None = None,
    velocities_px_per_s: npt.ArrayLike | None = None,
    track_ids: npt.ArrayLike | None = None,
    sigmas: npt.ArrayLike | None = None,
    object_biases: ObjectBiases | None = None,
    blocks_out: list[BlockResult] | None = None,
) -> list[WindowResult]:
    """Solve every window of the pairs (``t_ns [N]``, ``points_radar [N, 3]``, ``uv_px [N, 2]``) and run the test.

    The change-point test runs on disjoint detection blocks (:func:`detect_changes`); each window carries the
    test's state after the blocks that end within it (``alarm`` true when any of them fired); ``track_ids [N]``
    (the camera track of each pair, negative = unknown) serve its track debiasing; ``sigmas [N, 5]`` (the pairs'
    own 1σ, :func:`detect_changes`) weight the pairs of the blocks and of the windows; ``object_biases`` (the pairs'
    objects and the spreads of their shared offsets) widen each window's covariance as in the batch solve (the
    blocks' test sets its own noise scale).  A window that cannot be
    solved (too few pairs, degenerate, no consensus) is reported with its reason.  ``blocks_out``, when given,
    receives every block in time order.  Raises :class:`CalibrationError` when no window could be solved.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    p = np.asarray(points_radar, dtype=np.float64)
    uv = np.asarray(uv_px, dtype=np.float64)
    vr = None if velocities_radar_mps is None else np.asarray(velocities_radar_mps, dtype=np.float64)
    vp = None if velocities_px_per_s is None else np.asarray(velocities_px_per_s, dtype=np.float64)
    sig = None if sigmas is None else np.asarray(sigmas, dtype=np.float64).reshape(-1, 5)
    blocks = detect_changes(
        t,
        p,
        uv,
        intrinsics,
        solver,
        online,
        nominal=nominal,
        track_ids=track_ids,
        sigmas=sig,
        object_biases=object_biases,
    )
    if blocks_out is not None:
        blocks_out.extend(blocks)
    next_block = 0
    status: ChangeStatus | None = None
    out: list[WindowResult] = []
    for start, end in window_bounds(t, online.window_s, online.step_s):
        alarm = False
        while next_block < len(blocks) and blocks[next_block].end_ns <= end:
            b_status = blocks[next_block].status
            next_block += 1
            if b_status is not None:
                status = b_status
                alarm = alarm or b_status.alarm
        change = None if status is None else status._replace(alarm=alarm)
        rows = np.flatnonzero((t >= start) & (t < end)).astype(np.int64)
        if rows.size == 0:
            out.append(WindowResult(start, end, rows, None, "no correspondences in the window", change))
            continue
        try:
            sol = solve_extrinsic(
                p[rows],
                uv[rows],
                intrinsics,  # type: ignore[arg-type]  # CameraIntrinsics (read-only K, D) or a CameraModel
                solver,
                velocities_radar_mps=None if vr is None else vr[rows],
                velocities_px_per_s=None if vp is None else vp[rows],
                sigmas=None if sig is None else PairSigmas(*(sig[rows, i] for i in range(5))),
                object_biases=None if object_biases is None else object_biases.select(rows),
            )
        except CalibrationError as err:
            out.append(WindowResult(start, end, rows, None, str(err), change))
            continue
        out.append(WindowResult(start, end, rows, sol, None, change))
    if not any(w.solution is not None for w in out):
        errors = [w.error or "" for w in out]
        first = errors[0]
        more = len(errors) - 1
        alike = f" (and {more} more window(s): {len(set(errors)) - 1} other message(s))" if more else ""
        raise CalibrationError(f"no window of {online.window_s:g} s could be calibrated: {first}{alike}")
    return out


__all__ = [
    "BlockResult",
    "ChangeDetector",
    "ChangeStatus",
    "DetectableSummary",
    "OnlineConfig",
    "PoseEstimate",
    "RotationFit",
    "WindowResult",
    "detect_changes",
    "fit_rotation",
    "normalised_deviation_sq",
    "pose_deviation",
    "robust_axis_scales",
    "solve_windows",
    "summarise_detectable",
    "window_bounds",
    "window_covariance",
]
