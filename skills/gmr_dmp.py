"""GMRDMP: a movement primitive learned by GMM/GMR from several demonstrations.

Two formulations behind one movement_primitives-style API (``imitate``, ``configure``,
``step``, ``open_loop``, ``reset``), chosen by ``formulation=``:

``"modulated"`` (default, the thesis, METHOD §7)
    GMR learns the velocity profile ``F(s)``; each tick a spring-damper towards the goal,
    ``a = Kp (g - x) - Kd v``, ``v_s = v + dt a``, is blended with it,
    ``v <- gamma(s) F(s') + (1 - gamma(s)) v_s``, ``x <- x + v dt``, with a schedule
    gamma(s) that reaches 0 at ``s = 1`` (:mod:`skills.schedule`).

``"forcing"`` (METHOD §7b)
    The DMP transformation system ``tau^2 a = alpha_z (beta_z (g - x) - tau v) + f(s)``,
    ``beta_z = alpha_z / 4``, whose forcing term is the GMR mean over the phase
    ``s = t / tau`` learned from *all* demonstrations, and 0 from ``s = 1`` on, so the
    critically damped system then converges to ``g`` from any start, for any goal.
    Goal adaptation (``goal_scaling``, :mod:`skills.goal_scaling`): by default
    ``"similarity"``, ``f`` is rotated by the minimal rotation from the demonstrations' mean
    start-goal direction to the new one and scaled by ``||g - x0|| / D`` (D: mean
    demonstrated start-goal distance); each demonstration's target is mapped back by its own
    inverse transform in training. Ijspeert's per-dimension
    ``(g_i - x0_i) / (g_demo,i - x0_demo,i)`` divides by a number that vanishes whenever
    start and goal coincide in one dimension (the pydmps / movement_primitives complaint);
    a norm ratio against a training constant and a rotation never divide by a small number,
    and when the new start and goal coincide ``f`` fades out and the skill simply holds.
    On LASA "similarity" beats "amplitude" (pure norm scaling) and "none" (f as learned):
    leave-one-out mean RMSE 3.31 / 4.48 / 4.52 over the 30 shapes, each demonstration at its
    own time stamps (``benchmarks/lasa.py``); "none" is, as expected, the DMP of the mean
    demonstration's 4.50. Demonstrations whose start and goal nearly coincide (a gesture)
    are kept at their size, not divided by their tiny displacement (:mod:`skills.goal_scaling`).

Temporal scaling, both formulations: ``configure(execution_time=T)`` (or the settable
``execution_time_``, as movement_primitives) runs the same path in the time ``T`` instead of
the demonstrations' mean ``tau_`` (:attr:`RolloutMixin.execution_time_`). In the modulated
formulation the learned velocity is faded near a zero displacement, so a motion whose start
is its goal holds still (:func:`skills.goal_scaling.velocity_gain`).

Pose skills (7-D data ``[x, y, z, qx, qy, qz, qw]``) learn linear and angular velocity
jointly. ``orientation="geodesic"`` (default) runs the spring-damper / DMP on the angular
velocity with the error ``log(q_goal q^-1)`` as a rotation vector and integrates on the unit
sphere; ``orientation="quaternion"`` is the thesis's variant: the linear system runs on
``qx, qy, qz`` and ``qw = sqrt(1 - qx^2 - qy^2 - qz^2)`` (erratum fixed); start and goal are
put in the ``qw >= 0`` hemisphere, so it cannot represent rotations through ``qw = 0``.
Its learned rates are finite differences of the hemisphere-aligned ``qx, qy, qz`` (what the
thesis gets by converting RPY rates to quaternion rates, without the Euler singularity).

The GMR is one joint model phase -> all outputs by default (``gmr_mode="joint"``): it keeps
the correlations between outputs and computes one set of weights per tick;
``gmr_mode="per_component"`` is the thesis's one model per output.

Units: times in s; positions in the data's units (metres for the robot); rates per second.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from hal.demonstration import QUATERNION_TOLERANCE
from hal.pose import align_hemisphere, normalize
from skills.exceptions import SkillError
from skills.gmm import fit_gmm
from skills.gmr import GMR, PerComponentGMR
from skills.goal_scaling import GOAL_SCALINGS, goal_transform
from skills.preprocessing import resample_phase, smooth, validate_demonstrations
from skills.registry import SkillParams, register_skill, signature_defaults
from skills.rollout import RolloutMixin
from skills.schedule import Schedule
from skills.serialization import gmr_from_arrays, gmr_to_arrays
from skills.skill import FloatArray, Skill
from skills.targets import forcing_targets, velocity_targets

_CHOICES = {
    "formulation": ("forcing", "modulated"),
    "orientation": ("geodesic", "quaternion"),
    "goal_scaling": GOAL_SCALINGS,
    "gmr_mode": ("joint", "per_component"),
}


@register_skill("gmr_dmp")
class GMRDMP(RolloutMixin, Skill):
    """Movement primitive learned from several demonstrations by GMM/GMR.

    Args:
        n_components: GMM components K, or ``"bic"`` (``"auto"``) to choose K in 2..15 by
            BIC.
        formulation: ``"modulated"`` (thesis) or ``"forcing"`` (DMP with a GMR forcing term).
        schedule: gamma schedule of the modulated formulation (:mod:`skills.schedule`).
        kp, kd: spring-damper gains of the modulated formulation [1/s^2, 1/s].
        alpha_z: DMP damping of the forcing formulation; ``beta_z = alpha_z / 4``.
        goal_scaling: ``"similarity"``, ``"amplitude"`` or ``"none"`` (forcing formulation).
        orientation: ``"geodesic"`` or ``"quaternion"`` (pose skills only).
        pose: whether the data are pose7 ``[x, y, z, qx, qy, qz, qw]``; ``None``: by the
            layout, 7 columns are pose7 (their quaternions must then be unit, else
            :class:`SkillError`; ``pose=False`` learns 7 columns as plain numbers).
        gmr_mode: ``"joint"`` or ``"per_component"``.
        n_samples: phase samples per demonstration after resampling (thesis: 200).
        smoothing_sigma: Gaussian smoothing of the raw samples, in samples (0 = none).
        reg_covar: GMM covariance regularisation, relative to each column's variance.
        random_state: seed of EM.
        tol_pos: position tolerance of :meth:`converged`; None = 1e-3 of the data's extent.
        tol_rot: orientation tolerance [rad].
    """

    #: the parameters' model (task-file schema and checks): :class:`GMRDMPParams`
    Params: ClassVar[type[SkillParams]]

    @property
    def duration(self) -> float:
        """The motion's duration in s: :attr:`execution_time_`, by default the
        demonstrations' mean ``tau_``."""
        return float(self.execution_time_)

    @property
    def is_pose(self) -> bool:
        """Whether the trained skill steps pose7 (False: untrained, or plain numbers)."""
        return bool(getattr(self, "pose_", False)) and getattr(self, "n_dims_", 0) == 7

    def __init__(
        self,
        n_components: int | str = 8,
        formulation: str = "modulated",
        schedule: str = "parabolic",
        kp: float = 100.0,
        kd: float = 20.0,
        alpha_z: float = 25.0,
        goal_scaling: str = "similarity",
        orientation: str = "geodesic",
        pose: bool | None = None,
        gmr_mode: str = "joint",
        n_samples: int = 200,
        smoothing_sigma: float = 2.0,
        reg_covar: float = 1e-6,
        random_state: int = 0,
        tol_pos: float | None = None,
        tol_rot: float = 0.01,
    ) -> None:
        for name, allowed in _CHOICES.items():
            value = locals()[name]
            if value not in allowed:
                raise SkillError(f"unknown {name} {value!r}; valid: {', '.join(allowed)}")
        if isinstance(n_components, bool) or not (
            n_components in ("bic", "auto") or (isinstance(n_components, int) and n_components >= 1)
        ):
            raise SkillError(f"expected n_components >= 1, 'bic' or 'auto', got {n_components!r}")
        if pose not in (None, True, False):
            raise SkillError(f"expected pose as true, false or null, got {pose!r}")
        for name, value in (("kp", kp), ("kd", kd), ("alpha_z", alpha_z), ("tol_rot", tol_rot)):
            if not (math.isfinite(value) and value > 0.0):
                raise SkillError(f"expected {name} > 0, got {value!r}")
        if n_samples < 3:
            raise SkillError(f"expected n_samples >= 3, got {n_samples}")
        self.n_components = n_components
        self.formulation = formulation
        self.schedule = schedule
        self.kp = float(kp)
        self.kd = float(kd)
        self.alpha_z = float(alpha_z)
        self.goal_scaling = goal_scaling
        self.orientation = orientation
        self.pose = pose
        self.gmr_mode = gmr_mode
        self.n_samples = int(n_samples)
        self.smoothing_sigma = float(smoothing_sigma)
        self.reg_covar = float(reg_covar)
        self.random_state = int(random_state)
        self.tol_pos = tol_pos
        self.tol_rot = float(tol_rot)
        self._gamma = Schedule(schedule)
        self.model_: GMR | PerComponentGMR | None = None

    # ------------------------------------------------------------------ learning
    def get_params(self) -> dict[str, Any]:
        """Constructor parameters (JSON-able), as the registry stores them."""
        names = GMRDMP.__init__.__code__.co_varnames[1 : GMRDMP.__init__.__code__.co_argcount]
        return {n: getattr(self, n) for n in names}

    def imitate(self, T: FloatArray | Sequence[FloatArray], Y: Any) -> GMRDMP:
        """Learn from demonstrations.

        Args:
            T: (n_steps,) times [s] shared by all demonstrations, or one (n_i,) per demo.
            Y: (n_demos, n_steps, n_dims) positions, or a sequence of (n_i, n_dims) arrays;
                7-D pose data is ``[x, y, z, qx, qy, qz, qw]``.

        Raises:
            SkillError: see :func:`skills.preprocessing.validate_demonstrations`, and
                n_components above the number of training samples.
        """
        ts, ys = validate_demonstrations(T, Y)
        n_dims = ys[0].shape[1]
        # declared, or the layout (7 columns): never a numeric test over the data, which one
        # bad sample would turn into a 7-D non-pose skill
        is_pose = n_dims == 7 if self.pose is None else self.pose
        if is_pose and n_dims != 7:
            raise SkillError(f"expected pose demonstrations with 7 elements, got {n_dims}")
        if is_pose:
            _check_unit_quaternions(ys)
        lin, rot = [], []
        for t, y in zip(ts, ys):
            if is_pose:
                qs = normalize(align_hemisphere(y[:, 3:]))  # q and -q: one continuous sign
                if self.orientation == "quaternion" and qs[0, 3] < 0.0:
                    qs = -qs
                y = np.hstack([y[:, :3], qs])
            y = resample_phase(t, smooth(y, self.smoothing_sigma), self.n_samples)
            if is_pose:
                qs = normalize(y[:, 3:])
                if self.orientation == "quaternion":
                    lin.append(np.hstack([y[:, :3], qs[:, :3]]))
                else:
                    lin.append(y[:, :3])
                    rot.append(qs)
            else:
                lin.append(y)
        taus = [float(t[-1] - t[0]) for t in ts]
        self.n_dims_ = n_dims
        self.pose_ = bool(is_pose)
        self.tau_ = float(np.mean(taus))
        self.dt_ = float(np.median(np.concatenate([np.diff(t) for t in ts])))
        n_pos = 3 if is_pose else n_dims
        positions = np.vstack([y[:, :n_pos] for y in lin])
        self.extent_ = float(np.max(np.ptp(positions, axis=0)))
        disp = np.array([y[-1, :n_pos] - y[0, :n_pos] for y in lin])
        self.amplitude_ = float(np.mean(np.linalg.norm(disp, axis=1)))
        mean_disp = disp.mean(axis=0)
        n_mean = float(np.linalg.norm(mean_disp))
        self.direction_ = mean_disp / n_mean if n_mean > 1e-12 else np.eye(n_pos)[0]
        geo_rot = rot if (is_pose and self.orientation == "geodesic") else None
        if self.formulation == "modulated":
            data = velocity_targets(lin, geo_rot, self.tau_)
        else:
            inv: list[FloatArray] = [
                np.asarray(np.linalg.pinv(m), dtype=float)
                for m in (
                    goal_transform(
                        d, self.direction_, self.amplitude_, self.goal_scaling, self.extent_
                    )
                    for d in disp
                )
            ]
            data = forcing_targets(lin, geo_rot, taus, self.alpha_z, self.alpha_z / 4.0, inv, n_pos)
        self.model_ = self._fit(data)
        self.training_data_ = data  # (n, 1 + n_out) rows [s, targets]; not saved with the model
        self.start_ = np.mean([y[0] for y in ys], axis=0)
        self.goal_ = np.mean([y[-1] for y in ys], axis=0)
        if is_pose:
            self.start_[3:] = normalize(self.start_[3:])
            self.goal_[3:] = normalize(self.goal_[3:])
        self.configure(start=self.start_, goal=self.goal_)
        return self

    def _fit(self, data: FloatArray) -> GMR | PerComponentGMR:
        kw = {"reg_covar": self.reg_covar, "random_state": self.random_state}
        if self.gmr_mode == "joint":
            return GMR(fit_gmm(data, self.n_components, **kw))  # type: ignore[arg-type]
        return PerComponentGMR(
            [
                GMR(fit_gmm(data[:, [0, j]], self.n_components, **kw))  # type: ignore[arg-type]
                for j in range(1, data.shape[1])
            ]
        )

    def _require_model(self) -> GMR | PerComponentGMR:
        if self.model_ is None:
            raise SkillError("expected a trained skill (call imitate first), got an untrained one")
        return self.model_

    def predict(self, phase: FloatArray) -> tuple[FloatArray, FloatArray]:
        """GMR mean (n, n_out) and conditional covariance (n, n_out, n_out) at phases (n,).

        Outputs: velocities (modulated) or forcing terms (forcing), ``[linear, angular]``.
        A monitor can compare the measured rates against ``mean +- 2 sqrt(diag(cov))``.
        """
        return self._require_model().predict_with_covariance(np.atleast_1d(phase))

    def conditional_covariance(self, phase: float | None = None) -> FloatArray:
        """(n_out, n_out) conditional covariance of the learned model at ``phase``
        (default: the current phase, clipped to [0, 1])."""
        s = min(max(self.phase if phase is None else phase, 0.0), 1.0)
        return self.predict(np.array([s]))[1][0]

    # ------------------------------------------------------------------ persistence
    def to_arrays(self) -> dict[str, FloatArray]:
        """Learned state as float arrays (NPZ-able, exact round trip)."""
        arrays = gmr_to_arrays(self._require_model())
        scalars = [
            self.n_dims_,
            float(self.pose_),
            self.tau_,
            self.dt_,
            self.extent_,
            self.amplitude_,
        ]
        arrays["scalars"] = np.array(scalars, dtype=float)
        arrays["start"] = np.asarray(self.start_, dtype=float)
        arrays["goal"] = np.asarray(self.goal_, dtype=float)
        arrays["direction"] = np.asarray(self.direction_, dtype=float)
        return arrays

    @classmethod
    def from_arrays(cls, params: dict[str, Any], arrays: dict[str, FloatArray]) -> GMRDMP:
        """Rebuild a trained primitive from :meth:`get_params` and :meth:`to_arrays`.

        Raises:
            SkillError: a missing array, one of the wrong shape (for the stored dimensions
                and layout), NaN or inf, or a stored pose flag the parameters contradict.
        """
        prim = cls(**params)
        scalars = _array(arrays, "scalars", (6,))
        n_dims, pose, prim.tau_, prim.dt_, prim.extent_, prim.amplitude_ = (
            float(v) for v in scalars
        )
        if not (n_dims == int(n_dims) >= 1 and pose in (0.0, 1.0)):
            raise SkillError(f"expected scalars [n_dims >= 1, pose 0 or 1, ...], got {scalars}")
        prim.n_dims_ = int(n_dims)
        prim.pose_ = bool(pose)
        if (prim.pose_ and prim.n_dims_ != 7) or prim.pose not in (None, prim.pose_):
            raise SkillError(
                f"stored pose={prim.pose_} with {prim.n_dims_} dimensions contradicts "
                f"pose={prim.pose}"
            )
        n_pos = 3 if prim.pose_ else prim.n_dims_
        if not (prim.tau_ > 0.0 and prim.dt_ > 0.0):
            raise SkillError(f"expected a positive duration and period, got {scalars}")
        prim.start_ = _array(arrays, "start", (prim.n_dims_,)).copy()
        prim.goal_ = _array(arrays, "goal", (prim.n_dims_,)).copy()
        prim.direction_ = _array(arrays, "direction", (n_pos,)).copy()
        n_out = 6 if prim.pose_ else prim.n_dims_
        prim.model_ = gmr_from_arrays(arrays)
        if isinstance(prim.model_, PerComponentGMR) != (prim.gmr_mode == "per_component"):
            raise SkillError(f"the stored mixture does not fit gmr_mode={prim.gmr_mode!r}")
        if prim.model_.n_outputs != n_out:
            raise SkillError(
                f"expected a mixture with {n_out} outputs for {prim.n_dims_}-D "
                f"{'pose' if prim.pose_ else 'data'}, got {prim.model_.n_outputs}"
            )
        prim.configure(start=prim.start_, goal=prim.goal_)
        return prim


_DEFAULT = signature_defaults(GMRDMP)


class GMRDMPParams(SkillParams):
    """Parameters of the ``gmr_dmp`` skill type: :class:`GMRDMP`'s constructor's, with
    its defaults; the constructor checks the values again (its messages are the same)."""

    n_components: Annotated[int, Field(ge=1)] | Literal["bic", "auto"] = Field(
        _DEFAULT["n_components"],
        description="GMM components K (an integer >= 1), or bic / auto: K in 2..15 chosen "
        "by the Bayesian information criterion",
    )
    formulation: Literal["forcing", "modulated"] = Field(
        _DEFAULT["formulation"],
        description="modulated: GMR velocities blended with a spring-damper to the goal by "
        "the schedule (the thesis); forcing: a DMP with a GMR forcing term",
    )
    schedule: Literal["linear", "parabolic", "exponential", "second_order", "pd", "learned"] = (
        Field(
            _DEFAULT["schedule"],
            description="gamma(s) of the modulated formulation, the weight of the learned "
            "velocity against the spring-damper (skills.schedule)",
        )
    )
    kp: float = Field(
        _DEFAULT["kp"],
        gt=0.0,
        description="spring gain of the modulated formulation's spring-damper, 1/s^2 (> 0)",
    )
    kd: float = Field(
        _DEFAULT["kd"],
        gt=0.0,
        description="damping gain of the modulated formulation's spring-damper, 1/s (> 0)",
    )
    alpha_z: float = Field(
        _DEFAULT["alpha_z"],
        gt=0.0,
        description="DMP damping of the forcing formulation (> 0); beta_z = alpha_z / 4 "
        "(critically damped)",
    )
    goal_scaling: Literal["amplitude", "none", "similarity"] = Field(
        _DEFAULT["goal_scaling"],
        description="how the forcing formulation adapts the learned forcing term to a new "
        "start and goal: similarity (rotated and scaled), amplitude (scaled), none",
    )
    orientation: Literal["geodesic", "quaternion"] = Field(
        _DEFAULT["orientation"],
        description="pose skills: geodesic (the angular velocity, unit-sphere integration) "
        "or quaternion (the thesis: qx, qy, qz as linear states)",
    )
    pose: bool | None = Field(
        _DEFAULT["pose"],
        description="whether the data are pose7 [x, y, z, qx, qy, qz, qw]; null: 7 columns "
        "are a pose (their quaternions must be unit), false: plain numbers",
    )
    gmr_mode: Literal["joint", "per_component"] = Field(
        _DEFAULT["gmr_mode"],
        description="joint: one GMR from the phase to all outputs; per_component: one per "
        "output (the thesis)",
    )
    n_samples: int = Field(
        _DEFAULT["n_samples"],
        ge=3,
        description="phase samples per demonstration after resampling (>= 3; thesis: 200)",
    )
    smoothing_sigma: float = Field(
        _DEFAULT["smoothing_sigma"],
        description="Gaussian smoothing of the raw samples, in samples (0 or less: none)",
    )
    reg_covar: float = Field(
        _DEFAULT["reg_covar"],
        description="GMM covariance regularisation, relative to each column's variance",
    )
    random_state: int = Field(
        _DEFAULT["random_state"], description="seed of EM (same seed, same model)"
    )
    tol_pos: float | None = Field(
        _DEFAULT["tol_pos"],
        description="position tolerance of converged(), in the data's units (m); null: 1e-3 "
        "of the demonstrations' extent",
    )
    tol_rot: float = Field(
        _DEFAULT["tol_rot"], gt=0.0, description="orientation tolerance of converged(), rad (> 0)"
    )


GMRDMP.Params = GMRDMPParams


def _array(arrays: dict[str, FloatArray], name: str, shape: tuple[int, ...]) -> FloatArray:
    """``arrays[name]`` as floats, checked: present, of ``shape``, finite."""
    if name not in arrays:
        raise SkillError(f"model arrays lack {name!r}")
    a = np.asarray(arrays[name], dtype=float)
    if a.shape != shape:
        raise SkillError(f"expected model array {name!r} of shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise SkillError(f"model array {name!r} holds NaN or inf")
    return a


def _check_unit_quaternions(ys: Sequence[FloatArray]) -> None:
    """Pose7 demonstrations' quaternion columns are unit (to :data:`QUATERNION_TOLERANCE`)."""
    for i, y in enumerate(ys):
        norm = np.linalg.norm(y[:, 3:], axis=1)
        off = np.abs(norm - 1.0) > QUATERNION_TOLERANCE
        if off.any():
            k = int(np.argmax(off))
            raise SkillError(
                f"expected unit quaternions in columns 3-6 of pose demonstration {i}, got "
                f"norm {norm[k]:.4g} at sample {k} (pose=False learns 7 columns as plain "
                "numbers)"
            )
