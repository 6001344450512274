"""The scenario: validated, immutable pydantic models of a whole simulation setup.

One model per section of the scenario YAML (``src/auvdmpc/config/scenarios/paper.yaml``
is the reference; docs/scenario.md documents every field). The default of every field is
the paper's Section 4 setup with the decisions of docs/decisions.md, so a scenario file only
lists what differs: ``name: x`` alone is the paper scenario named ``x``.

Every number must be finite and in range; checks that involve several fields (the plant
step dividing the controller period, the graph reaching every AUV, explicit positions
respecting r_s, the result fitting in memory, ...) run in the model validators and report
the field path, the bad value and what is allowed (:class:`~auvdmpc.config.errors.InvalidField`,
translated to :class:`~auvdmpc.config.errors.ScenarioError` by the loader).
"""

from __future__ import annotations

import math
from typing import Any, Literal, get_args

import numpy as np
from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from auvdmpc.config.comm import CommConfig
from auvdmpc.config.errors import InvalidField, describe_value
from auvdmpc.config.faults import (
    Faults,
)
from auvdmpc.config.fields import (
    BACKEND_PATTERN,
    DIAMOND_SIZE,
    DIVISION_TOLERANCE,
    MAX_PLANT_STEP,
    NAME_PATTERN,
    NU_COMPONENTS,
    TAU_COMPONENTS,
    Bit,
    Count,
    CountVec5,
    Interval,
    NonNegativeInt,
    NonNegativeReal,
    ObserverKind,
    PoleVec5,
    PositiveReal,
    PositiveVec5,
    Real,
    Section,
    StrictBool,
    Vec3,
    Vec5,
    check_bounds,
    field_error,
)
from auvdmpc.config.geometry import (
    MAX_PLACEMENT_DENSITY,
    closest_pair,
    placement_density,
    ring_adjacency,
)
from auvdmpc.config.memory import MEMORY_LIMIT_BYTES, gigabytes, pair_bytes, run_memory_bytes
from auvdmpc.config.navigation import NavigationConfig
from auvdmpc.config.world import (
    DisturbanceConfig,
    ReferenceConfig,
    UncertaintyConfig,
    VehicleConfig,
)
from auvdmpc.formation import CommunicationGraph, formation_offsets
from auvdmpc.scheme import Scheme


# -- formation and communication -----------------------------------------------------------
class FormationConfig(Section):
    """Formation offsets r_if (Section 2, docs/decisions.md 'Reference and formation')."""

    kind: Literal["diamond", "line", "wedge", "circle", "grid", "explicit"] = Field(
        default="diamond", description="Shape; diamond is Section 4's (four AUVs)."
    )
    n_auv: Count = Field(default=4, description="Number of AUVs N.")
    spacing: PositiveReal = Field(
        default=7.5,
        description="Distance between neighbouring slots [m] (line, wedge, grid); "
        "radius for circle; unused by diamond and explicit.",
    )
    offsets: tuple[Vec3, ...] | None = Field(
        default=None, description="Explicit offsets [[x, y, z], ...] per AUV [m], earth frame."
    )

    @model_validator(mode="after")
    def _shape(self) -> FormationConfig:
        """Diamond needs four AUVs; explicit needs one distinct offset per AUV."""
        if self.kind == "diamond" and self.n_auv != DIAMOND_SIZE:
            raise InvalidField(
                "n_auv",
                f"{self.n_auv} AUVs with kind 'diamond'; allowed: exactly {DIAMOND_SIZE} "
                "(Section 4), or another kind",
            )
        if self.kind != "explicit" and self.offsets is not None:
            raise InvalidField(
                "offsets",
                f"given but formation.kind is {self.kind!r}; allowed: null unless kind is "
                "'explicit'",
            )
        if self.kind == "explicit" and self.offsets is None:
            raise InvalidField("offsets", "required when formation.kind is 'explicit'")
        if self.offsets is not None and len(self.offsets) != self.n_auv:
            raise InvalidField(
                "offsets",
                f"{len(self.offsets)} offsets for n_auv = {self.n_auv}; allowed: exactly "
                "one [x, y, z] per AUV",
            )
        pair = closest_pair(np.asarray(self.offsets)) if self.offsets is not None else None
        if pair is not None and pair[2] == 0:
            i, j, _ = pair
            raise InvalidField(
                "offsets",
                f"AUVs {i + 1} and {j + 1} share the slot {list((self.offsets or ())[i])}; "
                "allowed: distinct slots",
            )
        return self

    @field_validator("n_auv")
    @classmethod
    def _pairs_fit(cls, n_auv: int) -> int:
        """Reject a fleet whose pairwise arrays alone exceed the memory limit."""
        need = pair_bytes(n_auv)
        if need > MEMORY_LIMIT_BYTES:
            raise ValueError(
                f"{n_auv} AUVs would need at least {gigabytes(need)} (the values kept per "
                f"AUV pair alone); allowed: at most {gigabytes(MEMORY_LIMIT_BYTES)} per run"
            )
        return n_auv

    def slots(self) -> np.ndarray:
        """Offsets r_if, (N, 5), from :func:`auvdmpc.formation.formation_offsets`.

        Raises
        ------
        InvalidField
            When the formation module rejects the geometry (e.g. two AUVs on one slot).
        """
        try:
            return formation_offsets(self.kind, self.n_auv, self.spacing, self.offsets)
        except ValueError as exc:
            raise field_error(exc) from None


class TopologyConfig(Section):
    """Directed communication graph (Section 2.2; docs/decisions.md 'Communication').

    When omitted, the scenario fills in :func:`ring_adjacency` and every AUV hearing the
    leader.
    """

    adjacency: tuple[tuple[Bit, ...], ...] = Field(
        description="N x N 0/1 matrix; a_ij = 1 when AUV i hears AUV j (rows are listeners)."
    )
    hears_leader: tuple[StrictBool, ...] = Field(
        description="Per AUV: does it receive the virtual leader's eta_r (eq. (30))."
    )
    exchanges_per_step: Count = Field(
        default=1,
        description="Plan exchanges (Jacobi iterations) per controller period; only 1 "
        "(one exchange per period) is implemented.",
    )

    @field_validator("exchanges_per_step")
    @classmethod
    def _one_exchange(cls, value: int) -> int:
        """Only one exchange per period is implemented (docs/decisions.md 'Communication')."""
        if value != 1:
            raise ValueError(
                f"{value} exchanges per period are not implemented; allowed: 1 (the closed "
                "loop exchanges plans once per controller period)"
            )
        return value

    def graph(self) -> CommunicationGraph:
        """The validated :class:`auvdmpc.formation.CommunicationGraph` of this topology.

        Raises
        ------
        InvalidField
            Self-loops, or an AUV the leader cannot reach (docs/decisions.md 'Communication').
        """
        try:
            return CommunicationGraph(self.adjacency, self.hears_leader)
        except ValueError as exc:
            raise field_error(exc) from None


# -- initial states ------------------------------------------------------------------------
class InitialConfig(Section):
    """Initial states (Section 4): drawn from ranges with the seed, or given explicitly."""

    kind: Literal["random", "explicit"] = Field(
        default="random", description="random: uniform in the ranges below; explicit: eta below."
    )
    x: Interval = Field(default=(10.0, 40.0), description="Range [lo, hi] of x [m].")
    y: Interval = Field(default=(0.0, 30.0), description="Range [lo, hi] of y [m].")
    z: Interval = Field(default=(-10.0, 0.0), description="Range [lo, hi] of z [m].")
    theta: Interval = Field(
        default=(-math.pi / 18, math.pi / 18), description="Range [lo, hi] of theta [rad]."
    )
    psi: Interval = Field(default=(0.0, math.pi), description="Range [lo, hi] of psi [rad].")
    min_separation: NonNegativeReal = Field(
        default=4.0, description="A random draw closer than this [m] to an earlier AUV is redrawn."
    )
    eta: tuple[Vec5, ...] | None = Field(
        default=None, description="Explicit [x, y, z, theta, psi] per AUV (kind 'explicit')."
    )
    nu: tuple[Vec5, ...] | None = Field(
        default=None, description="Initial [u, v, w, q, r] per AUV; null: at rest."
    )

    @model_validator(mode="after")
    def _ranges(self) -> InitialConfig:
        """Ranges ordered, pitch away from +-pi/2, eta present exactly for kind explicit."""
        for name in ("x", "y", "z", "theta", "psi"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise InvalidField(name, f"[{lo:g}, {hi:g}] has lo > hi; allowed: lo <= hi")
        half_pi = math.pi / 2
        lo, hi = self.theta
        if lo <= -half_pi or hi >= half_pi:
            raise InvalidField(
                "theta",
                f"[{lo:g}, {hi:g}] reaches +-pi/2 where J(eta) of eq. (3) is "
                "singular; allowed: inside (-pi/2, pi/2)",
            )
        if self.kind == "explicit" and self.eta is None:
            raise InvalidField("eta", "required when initial.kind is 'explicit'")
        if self.kind == "random" and self.eta is not None:
            raise InvalidField(
                "eta", "given but initial.kind is 'random'; allowed: null, or kind 'explicit'"
            )
        for i, pose in enumerate(self.eta or ()):
            if not -half_pi < pose[3] < half_pi:
                raise InvalidField(
                    f"eta[{i}]",
                    f"theta = {pose[3]:g} of AUV {i + 1}; allowed: inside "
                    "(-pi/2, pi/2) (J(eta) of eq. (3) is singular at +-pi/2)",
                )
        return self


# -- observer and controllers ---------------------------------------------------------------
class ObserverConfig(Section):
    """Disturbance observer: FTESO (7), ESO (67) or FTESO (68); docs/decisions.md 'Observers'."""

    kind: ObserverKind = Field(
        default="fteso", description="Observer whose estimate is compensated."
    )
    compare: tuple[ObserverKind, ...] = Field(
        default=("eso", "fteso68"),
        description="Shadow observers fed the same signals, only logged (Figure 4).",
    )
    alpha1: Real = Field(default=0.75, description="alpha_1 of eq. (7), in (2/3, 1).")
    beta1: PositiveVec5 = Field(
        default=(20.0, 20.0, 20.0, 10.0, 10.0), description="beta_1, Table 1."
    )
    beta2: PositiveVec5 = Field(
        default=(160.0, 160.0, 160.0, 80.0, 80.0), description="beta_2, Table 1."
    )
    beta3: PositiveVec5 = Field(
        default=(160.0, 160.0, 160.0, 80.0, 80.0), description="beta_3, Table 1 (FTESO (7) only)."
    )

    @field_validator("alpha1")
    @classmethod
    def _alpha_range(cls, alpha1: float) -> float:
        """Eq. (7) needs alpha_1 in (2/3, 1) so that alpha_2, alpha_3 are in (0, 1)."""
        if not 2 / 3 < alpha1 < 1:
            raise ValueError(
                f"{alpha1:g} is outside (2/3, 1) (exclusive), which eq. (7) requires so that "
                "alpha_2 = 2 alpha_1 - 1 and alpha_3 = 3 alpha_1 - 2 lie in (0, 1)"
            )
        return alpha1

    @model_validator(mode="after")
    def _distinct(self) -> ObserverConfig:
        """Each observer runs once."""
        seen: set[str] = set()
        for k, name in enumerate(self.compare):
            if name == self.kind or name in seen:
                raise InvalidField(
                    f"compare[{k}]",
                    f"{name!r} is already run (observer.kind is "
                    f"{self.kind!r}); allowed: distinct observers other than kind",
                )
            seen.add(name)
        return self


class LaguerreConfig(Section):
    """Laguerre parameterisation of the increments, eqs. (43)-(53), one per input."""

    a: PoleVec5 = Field(description="Pole a_p per input, in [0, 1) (Table 1: 0.7).")
    M: CountVec5 = Field(description="Number of functions M_p per input, >= 1 (Table 1: 3).")


_PAPER_LAGUERRE = {"a": (0.7,) * 5, "M": (3,) * 5}


def _paper_laguerre() -> LaguerreConfig:
    return LaguerreConfig.model_validate(_PAPER_LAGUERRE)


def _check_horizon_settings(
    Np: int, Nc: int, laguerre: LaguerreConfig | None, constraint_samples: int | None
) -> None:
    """Nc <= Np; every M_p <= Np; constraint samples within the horizon."""
    if Nc > Np:
        raise InvalidField("Nc", f"{Nc} is larger than Np = {Np}; allowed: 1 <= Nc <= Np")
    if laguerre is not None:
        for p, m in enumerate(laguerre.M):
            if m > Np:
                raise InvalidField(
                    "laguerre.M",
                    f"M[{p}] = {m} is larger than Np = {Np}; allowed: "
                    "1 <= M_p <= Np (the functions span the prediction horizon)",
                )
    if constraint_samples is not None and constraint_samples > Np:
        raise InvalidField(
            "constraint_samples",
            f"{constraint_samples} is larger than Np = {Np}; allowed: null (every sample) or 1..Np",
        )


CollisionForm = Literal["robust", "midpoint", "paper"]
#: The values of ``outer.collision.form``.
COLLISION_FORMS: tuple[str, ...] = get_args(CollisionForm)


class CollisionConfig(Section):
    """Collision avoidance of eqs. (26)-(28) (docs/decisions.md 'Outer loop')."""

    enabled: StrictBool = Field(default=True, description="Impose the collision constraints.")
    r_s: PositiveReal = Field(default=3.0, description="Safety distance r_s [m] (Section 4).")
    r_d: PositiveReal = Field(
        default=6.0, description="Detection radius r_d [m] (Section 4), > r_s."
    )
    form: CollisionForm = Field(
        default="robust",
        description="robust rows against the neighbour's uncertain position (docs/safety.md), "
        "the midpoint half-plane (docs/decisions.md 'Outer loop') or the paper's eq. (27).",
    )
    margin: NonNegativeReal = Field(
        default=0.2, description="Extra distance of the midpoint form [m] per vehicle."
    )
    penalty: PositiveReal = Field(
        default=1.0e7, description="Exact (L1) penalty on the slack of the soft constraint."
    )
    tube: NonNegativeReal = Field(
        default=0.35, description="Robust form: tube eps of the real path around its plan [m]."
    )
    anchor: NonNegativeReal = Field(
        default=0.35, description="Robust form: largest ||p(k) - y(k|k-1)|| [m], <= tube."
    )
    heading_anchor: NonNegativeReal = Field(
        default=0.04, description="Robust form: largest attitude re-anchoring [rad]."
    )
    commitment: NonNegativeReal = Field(
        default=0.05, description="Robust form: commitment box half-width per lead [m]; 0: none."
    )
    pitch_max: PositiveReal = Field(
        default=0.5, description="Robust form: |theta| bound of the reachable set [rad], < pi/2."
    )
    guarantee_leads: Count = Field(
        default=1, description="Robust form: leads whose rows carry the full radius."
    )
    backup_tolerance: NonNegativeReal = Field(
        default=1.0e-3, description="Robust form: slack [m] above which the backup decides."
    )
    velocity_tube: NonNegativeReal = Field(
        default=0.2,
        description="Robust form, scheme (c): margin of the velocity bounds on u, v, w at "
        "lead 1, a share of each bound's half-width (its one-period prediction error).",
    )
    velocity_tube_growth: NonNegativeReal = Field(
        default=0.2,
        description="Robust form, scheme (c): growth of that share per lead (at least "
        "velocity_tube keeps the first lead's rows feasible from period to period).",
    )
    velocity_tube_max: NonNegativeReal = Field(
        default=0.6,
        description="Robust form, scheme (c): the share's largest value, >= velocity_tube, < 1.",
    )
    rate_tube: NonNegativeReal = Field(
        default=0.1,
        description="Robust form, scheme (c): margin of the q, r bounds, a share (< 1) of "
        "their half-width.",
    )

    @model_validator(mode="after")
    def _robust(self) -> CollisionConfig:
        """The tube holds the re-anchoring; the pitch bound keeps J of eq. (3) regular."""
        if self.anchor > self.tube:
            raise InvalidField(
                "anchor", f"{self.anchor:g} is larger than tube = {self.tube:g}; allowed: <= tube"
            )
        if self.pitch_max >= math.pi / 2:
            raise InvalidField("pitch_max", f"{self.pitch_max:g}; allowed: 0 < pitch_max < pi/2")
        if self.velocity_tube_max < self.velocity_tube:
            raise InvalidField(
                "velocity_tube_max",
                f"{self.velocity_tube_max:g} is smaller than velocity_tube = "
                f"{self.velocity_tube:g}; allowed: >= velocity_tube",
            )
        for name in ("velocity_tube_max", "rate_tube"):
            if getattr(self, name) >= 1.0:
                raise InvalidField(
                    name, f"{getattr(self, name):g}; allowed: a share of the half-width, < 1"
                )
        return self

    @model_validator(mode="after")
    def _radii(self) -> CollisionConfig:
        """Vehicles must be detected before they are too close: r_s < r_d."""
        if self.r_s >= self.r_d:
            raise InvalidField(
                "r_d", f"{self.r_d:g} is not larger than r_s = {self.r_s:g}; allowed: r_d > r_s"
            )
        return self


class OuterConfig(Section):
    """Outer (kinematic) loop, eqs. (18)-(33): velocity references from positions."""

    Np: Count = Field(default=20, description="Prediction horizon N_p1 (Table 1).")
    Nc: Count = Field(default=8, description="Control horizon N_c1 (Table 1), <= Np.")
    Q_f: PositiveVec5 = Field(default=(100.0,) * 5, description="Diagonal of Q_if, eq. (30).")
    Q_n: PositiveVec5 = Field(
        default=(100.0, 100.0, 100.0, 10.0, 10.0), description="Diagonal of Q_ij, eq. (30)."
    )
    R: PositiveVec5 = Field(default=(0.01,) * 5, description="Diagonal of R_i1, eq. (30).")
    du_max: Vec5 = Field(
        default=(0.2, 0.1, 0.2, 0.05, 0.05), description="Delta u_iv max, eq. (25)."
    )
    du_min: Vec5 = Field(
        default=(-0.2, -0.1, -0.2, -0.05, -0.05), description="Delta u_iv min, eq. (25)."
    )
    u_max: Vec5 = Field(default=(1.5, 1.0, 1.0, 0.05, 0.2), description="u_iv max, eq. (24).")
    u_min: Vec5 = Field(default=(-1.5, -1.0, -1.0, -0.05, -0.2), description="u_iv min, eq. (24).")
    jacobian: Literal["plan", "frozen"] = Field(
        default="plan",
        description="J along the previous plan (docs/decisions.md 'Outer loop') or frozen, "
        "eq. (19).",
    )
    laguerre: LaguerreConfig | None = Field(
        default_factory=_paper_laguerre,
        description="Laguerre settings (scheme a only); null: standard increments.",
    )
    constraint_samples: Count | None = Field(
        default=None,
        description="How many horizon samples (a count, spread evenly over Np) carry the "
        "constraints; null: all Np.",
    )
    collision: CollisionConfig = Field(
        default_factory=CollisionConfig, description="Collision avoidance."
    )

    @model_validator(mode="after")
    def _consistent(self) -> OuterConfig:
        """Horizons and bound pairs agree."""
        _check_horizon_settings(self.Np, self.Nc, self.laguerre, self.constraint_samples)
        check_bounds("du_min", self.du_min, "du_max", self.du_max, NU_COMPONENTS)
        check_bounds("u_min", self.u_min, "u_max", self.u_max, NU_COMPONENTS)
        return self


class TerminalConfig(Section):
    """Soft terminal constraint on the velocity error (Section 3.5; docs/decisions.md
    "Terminal constraint")."""

    enabled: StrictBool = Field(default=False, description="Penalise the terminal velocity error.")
    penalty: PositiveReal = Field(default=1.0e4, description="Weight of the terminal error.")


class InnerConfig(Section):
    """Inner (dynamic) loop, eqs. (34)-(42): forces from the velocity reference."""

    Np: Count = Field(default=10, description="Prediction horizon N_p2 (Table 1).")
    Nc: Count = Field(default=5, description="Control horizon N_c2 (Table 1), <= Np.")
    Q: PositiveVec5 = Field(default=(10.0,) * 5, description="Diagonal of Q_iv, eq. (41).")
    R: PositiveVec5 = Field(
        default=(1.0e-4,) * 5,
        description="Diagonal of R_i2, eq. (41); 1e-4, not Table 1's 0.1 (docs/decisions.md "
        "'Inner loop').",
    )
    du_max: Vec5 = Field(
        default=(50.0, 50.0, 100.0, 5.0, 5.0), description="Delta u_itau max, (38)."
    )
    du_min: Vec5 = Field(
        default=(-50.0, -50.0, -100.0, -5.0, -5.0), description="Delta u_itau min, eq. (38)."
    )
    tau_max: Vec5 = Field(
        default=(300.0, 500.0, 500.0, 7.0, 10.0), description="tau max, eq. (39)."
    )
    tau_min: Vec5 = Field(
        default=(-200.0, -500.0, -500.0, -7.0, -10.0), description="tau min, eq. (39)."
    )
    laguerre: LaguerreConfig | None = Field(
        default_factory=_paper_laguerre,
        description="Laguerre settings (scheme a only); null: standard increments.",
    )
    constraint_samples: Count | None = Field(
        default=None,
        description="How many horizon samples (a count, spread evenly over Np) carry the "
        "constraints; null: all Np.",
    )
    terminal: TerminalConfig = Field(
        default_factory=TerminalConfig, description="Terminal constraint (Section 3.5)."
    )

    @model_validator(mode="after")
    def _consistent(self) -> InnerConfig:
        """Horizons and bound pairs agree."""
        _check_horizon_settings(self.Np, self.Nc, self.laguerre, self.constraint_samples)
        check_bounds("du_min", self.du_min, "du_max", self.du_max, TAU_COMPONENTS)
        check_bounds("tau_min", self.tau_min, "tau_max", self.tau_max, TAU_COMPONENTS)
        return self


class SolverConfig(Section):
    """QP solver of both loops."""

    backend: str = Field(
        default="daqp", description="daqp, cvxpy, or qpsolvers:<name> (e.g. qpsolvers:quadprog)."
    )
    max_iterations: Count = Field(default=1000, description="Iteration limit of the solver.")
    tolerance: PositiveReal = Field(default=1.0e-9, description="Solver tolerance.")

    @field_validator("backend")
    @classmethod
    def _known_backend(cls, backend: str) -> str:
        """Only the supported backends."""
        if not BACKEND_PATTERN.fullmatch(backend):
            raise ValueError(
                f"unknown backend {backend!r}; allowed: 'daqp', 'cvxpy' or "
                "'qpsolvers:<name>' (e.g. 'qpsolvers:quadprog')"
            )
        return backend


class OutputConfig(Section):
    """What is logged (docs/results.md)."""

    log_every: Count = Field(default=10, description="Plant steps between logged samples.")
    compare_observers: StrictBool = Field(
        default=True, description="Run and log the shadow observers of observer.compare."
    )
    timings: StrictBool = Field(
        default=True,
        description="Record wall times (qp_time, controller_time, the *_time attributes); "
        "false writes 0, so the same scenario and seed give byte-identical result files.",
    )
    plans: StrictBool = Field(
        default=False,
        description="Log every vehicle's plan y(k+1..k+Np|k) of every period (variable "
        "plan; auvdmpc export-bag writes it as /auv<i>/plan): about 5 Np float64 per vehicle "
        "and period.",
    )
    stream_above_mb: PositiveReal = Field(
        default=200.0,
        description="Runs whose estimated logs exceed this many MB (10^6 bytes) stream them "
        "to disk in blocks of about an eighth of it instead of holding them in memory.",
    )


# -- the scenario --------------------------------------------------------------------------
def _raw_section(data: dict[str, Any], name: str) -> dict[str, Any]:
    value = data.get(name)
    return value if isinstance(value, dict) else {}


class Scenario(Section):
    """A complete, validated simulation setup (immutable).

    Build one with :func:`auvdmpc.config.load_scenario` (YAML),
    :func:`auvdmpc.config.builtin_scenario` or ``Scenario.model_validate(mapping)``. Every
    omitted field takes the value of the paper scenario
    (``src/auvdmpc/config/scenarios/paper.yaml``); an omitted ``topology`` is the ring of
    :func:`ring_adjacency` with every AUV hearing the leader.
    """

    name: str = Field(description="Name of the scenario (labels results and reports).")
    seed: NonNegativeInt = Field(
        default=47,
        description="Seed of every random draw (initial states, random uncertainty, noise).",
    )
    duration: PositiveReal = Field(default=600.0, description="Simulated time [s] (Section 4).")
    controller_period: PositiveReal = Field(
        default=0.5, description="T_s of both loops [s] (Table 1)."
    )
    plant_step: PositiveReal = Field(
        default=0.01, description="RK4 step of the plant and the observers [s], <= 0.02."
    )
    vehicle: VehicleConfig = Field(default_factory=VehicleConfig, description="Vehicle model.")
    uncertainty: UncertaintyConfig = Field(
        default_factory=UncertaintyConfig, description="Plant versus nominal model."
    )
    disturbance: DisturbanceConfig = Field(
        default_factory=DisturbanceConfig, description="External disturbances."
    )
    reference: ReferenceConfig = Field(
        default_factory=ReferenceConfig, description="Virtual leader trajectory."
    )
    formation: FormationConfig = Field(
        default_factory=FormationConfig, description="Formation shape and size."
    )
    topology: TopologyConfig = Field(description="Communication graph (filled if omitted).")
    initial: InitialConfig = Field(default_factory=InitialConfig, description="Initial states.")
    scheme: Literal["a", "b", "c"] = Field(
        default="a",
        description="a: FTESO + dual loop + Laguerre; b: FTESO + dual loop; c: single loop.",
    )
    observer: ObserverConfig = Field(
        default_factory=ObserverConfig, description="Disturbance observer."
    )
    outer: OuterConfig = Field(default_factory=OuterConfig, description="Outer loop.")
    inner: InnerConfig = Field(default_factory=InnerConfig, description="Inner loop.")
    solver: SolverConfig = Field(default_factory=SolverConfig, description="QP solver.")
    output: OutputConfig = Field(default_factory=OutputConfig, description="Logging.")
    faults: Faults = Field(default_factory=Faults, description="Injected faults (off).")
    comm: CommConfig = Field(
        default_factory=CommConfig, description="Link between the vehicles (ideal)."
    )
    navigation: NavigationConfig = Field(
        default_factory=NavigationConfig,
        description="Sensors and navigation filter of every AUV (off: the truth is seen).",
    )

    @field_validator("name")
    @classmethod
    def _printable_name(cls, name: str) -> str:
        """One printable line."""
        if not NAME_PATTERN.fullmatch(name) or name.strip() != name:
            raise ValueError(
                f"{describe_value(name)}; allowed: a non-empty single line of printable "
                "characters without leading or trailing spaces"
            )
        return name

    @model_validator(mode="before")
    @classmethod
    def _default_topology(cls, data: Any) -> Any:
        """Fill in the ring graph for the scenario's N where the topology is omitted."""
        if not isinstance(data, dict):
            return data
        paper_n = FormationConfig().n_auv
        n_auv = _raw_section(data, "formation").get("n_auv", paper_n)
        valid = isinstance(n_auv, int) and not isinstance(n_auv, bool) and n_auv >= 1
        if not valid or pair_bytes(n_auv) > MEMORY_LIMIT_BYTES:
            # formation.n_auv reports the error; the paper's graph keeps the rest checkable.
            n_auv = paper_n
        raw_topology = data.get("topology")
        if raw_topology is not None and not isinstance(raw_topology, dict):
            return data
        topology = dict(raw_topology or {})
        topology.setdefault("adjacency", ring_adjacency(n_auv))
        topology.setdefault("hears_leader", (True,) * n_auv)
        return {**data, "topology": topology}

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        """Checks that involve several sections."""
        self._check_timing()
        self._check_memory()
        self._check_topology()
        self._check_slots()
        self._check_initial()
        self._check_faults()
        noise, sensing = self.disturbance.sensor_noise, self.faults.sensing
        white = max(noise.position_sigma, noise.attitude_sigma, noise.velocity_sigma) > 0
        white |= max(sensing.position_sigma, sensing.velocity_sigma) > 0
        self.navigation.check_scenario(self.plant_step, white or sensing.dropout is not None)
        self.comm.check(self)
        return self

    # -- derived quantities ----------------------------------------------------------------
    @property
    def n_auv(self) -> int:
        """Number of AUVs N."""
        return self.formation.n_auv

    @property
    def steps_per_period(self) -> int:
        """Plant steps per controller period."""
        return round(self.controller_period / self.plant_step)

    @property
    def n_periods(self) -> int:
        """Whole controller periods in the run (a shorter remainder is not simulated)."""
        return math.floor(self.duration / self.controller_period + DIVISION_TOLERANCE)

    @property
    def n_observers(self) -> int:
        """Observers run per AUV: the active one plus the compared ones when logged."""
        return 1 + (len(self.observer.compare) if self.output.compare_observers else 0)

    def laguerre_for(self, loop: Literal["outer", "inner"]) -> LaguerreConfig | None:
        """Laguerre settings in effect for ``loop``: only scheme (a) uses them (Section 4)."""
        if loop not in ("outer", "inner"):
            raise ValueError(f"loop: expected 'outer' or 'inner', got {loop!r}")
        if not Scheme(self.scheme).laguerre:
            return None
        return self.outer.laguerre if loop == "outer" else self.inner.laguerre

    def memory_bytes(self) -> float:
        """Estimated memory of a run of this scenario (see :func:`run_memory_bytes`)."""
        return run_memory_bytes(
            self.n_auv,
            self.duration,
            self.controller_period,
            self.plant_step,
            self.output.log_every,
            self.n_observers,
            plan_values=5 * self.outer.Np if self.output.plans else 0,
        )

    # -- cross-field checks ----------------------------------------------------------------
    def _check_timing(self) -> None:
        if self.plant_step > MAX_PLANT_STEP:
            raise InvalidField(
                "plant_step",
                f"{self.plant_step:g} s is above {MAX_PLANT_STEP:g} s; the observers run at "
                "this step and become oscillatory or unstable above it (docs/decisions.md "
                "'Observers'); allowed: 0 < plant_step <= 0.02",
            )
        if self.controller_period > self.duration:
            raise InvalidField(
                "controller_period",
                f"{self.controller_period:g} s is longer than duration = {self.duration:g} s; "
                "allowed: at most the duration",
            )
        ratio = self.controller_period / self.plant_step
        if ratio < 1 - DIVISION_TOLERANCE or abs(ratio - round(ratio)) > (
            DIVISION_TOLERANCE * ratio
        ):
            raise InvalidField(
                "plant_step",
                f"{self.plant_step:g} s does not divide controller_period = "
                f"{self.controller_period:g} s (ratio {ratio:.6g}); allowed: "
                "controller_period / plant_step an integer",
            )

    def _check_memory(self) -> None:
        need = self.memory_bytes()
        if need > MEMORY_LIMIT_BYTES:
            raise InvalidField(
                "formation.n_auv",
                f"{self.n_auv} AUVs over {self.duration:g} s (logging every "
                f"{self.output.log_every} plant steps of {self.plant_step:g} s) would need "
                f"about {gigabytes(need)}; allowed: at most {gigabytes(MEMORY_LIMIT_BYTES)} "
                "per run: fewer AUVs, a shorter duration or a larger output.log_every",
            )

    def _check_topology(self) -> None:
        n = self.n_auv
        rows = self.topology.adjacency
        if len(rows) != n or any(len(row) != n for row in rows):
            shape = f"{len(rows)} rows of lengths {sorted({len(row) for row in rows})}"
            raise InvalidField(
                "topology.adjacency",
                f"{shape}; allowed: an N x N matrix with N = formation.n_auv = {n}",
            )
        if len(self.topology.hears_leader) != n:
            raise InvalidField(
                "topology.hears_leader",
                f"{len(self.topology.hears_leader)} entries; allowed: one per AUV ({n})",
            )
        self.topology.graph()

    def _check_slots(self) -> None:
        r_s = self.outer.collision.r_s
        pair = closest_pair(self.formation.slots()[:, :3])
        if pair is not None and pair[2] < r_s:
            i, j, distance = pair
            explicit = self.formation.kind == "explicit"
            raise InvalidField(
                "formation.offsets" if explicit else "formation.spacing",
                f"the {self.formation.kind} slots of AUVs {i + 1} and {j + 1} are "
                f"{distance:.3g} m apart; allowed: at least outer.collision.r_s = {r_s:g} m"
                + ("" if explicit else f" (spacing {self.formation.spacing:g} m is too small)"),
            )

    def _check_initial(self) -> None:
        n = self.n_auv
        initial = self.initial
        r_s = self.outer.collision.r_s
        for name in ("eta", "nu"):
            states = getattr(initial, name)
            if states is not None and len(states) != n:
                raise InvalidField(
                    f"initial.{name}",
                    f"{len(states)} states for formation.n_auv = {n}; allowed: one per AUV",
                )
        if initial.eta is not None:
            pair = closest_pair(np.asarray(initial.eta)[:, :3])
            if pair is not None and pair[2] < r_s:
                i, j, distance = pair
                raise InvalidField(
                    "initial.eta",
                    f"AUVs {i + 1} and {j + 1} start {distance:.3g} m apart; allowed: at "
                    f"least outer.collision.r_s = {r_s:g} m (docs/decisions.md 'Simulation')",
                )
            return
        if initial.min_separation < r_s:
            raise InvalidField(
                "initial.min_separation",
                f"{initial.min_separation:g} m is below outer.collision.r_s = {r_s:g} m; "
                "allowed: >= r_s (docs/decisions.md 'Simulation' uses r_s + 1)",
            )
        d = initial.min_separation
        # the box is > 0: d >= r_s > 0
        density = placement_density(n, d, initial.x, initial.y, initial.z)
        if n > 1 and density > MAX_PLACEMENT_DENSITY:
            raise InvalidField(
                "initial.min_separation",
                f"{n} AUVs at least {d:g} m apart do not fit by random placement in the "
                f"ranges x {list(initial.x)}, y {list(initial.y)}, z {list(initial.z)} "
                f"(packing density {density:.2g}); allowed: density <= "
                f"{MAX_PLACEMENT_DENSITY:g}: widen the ranges or lower min_separation",
            )

    def _check_faults(self) -> None:
        n = self.n_auv
        faults = self.faults

        def check_auv(path: str, auv: int) -> None:
            if auv > n:
                raise InvalidField(path, f"AUV {auv}; allowed: 1..{n} (formation.n_auv)")

        def check_time(path: str, t: float) -> None:
            if t > self.duration:
                raise InvalidField(path, f"{t:g} s; allowed: 0..duration = {self.duration:g} s")

        adjacency = self.topology.adjacency
        for k, link in enumerate(faults.comm.link_down):
            path = f"faults.comm.link_down[{k}]"
            check_auv(f"{path}.from", link.from_)
            check_auv(f"{path}.to", link.to)
            check_time(f"{path}.at", link.at)
            if link.from_ == 0:
                exists = self.topology.hears_leader[link.to - 1]
            else:
                exists = link.from_ != link.to and adjacency[link.to - 1][link.from_ - 1] == 1
            if not exists:
                sender = "the leader" if link.from_ == 0 else f"AUV {link.from_}"
                raise InvalidField(
                    path,
                    f"AUV {link.to} does not hear {sender} in the topology; allowed: an "
                    "existing link (topology.adjacency, topology.hears_leader)",
                )
        dropout = faults.sensing.dropout
        if dropout is not None:
            check_time("faults.sensing.dropout.end", dropout.end)
            if dropout.auv is not None:
                check_auv("faults.sensing.dropout.auv", dropout.auv)
        for k, degrade in enumerate(faults.actuation.degrade):
            check_auv(f"faults.actuation.degrade[{k}].auv", degrade.auv)
            check_time(f"faults.actuation.degrade[{k}].at", degrade.at)
        for k, stop in enumerate(faults.actuation.stop):
            check_auv(f"faults.actuation.stop[{k}].auv", stop.auv)
            check_time(f"faults.actuation.stop[{k}].at", stop.at)
        for k, failure in enumerate(faults.numerical.fail_qp_at):
            check_auv(f"faults.numerical.fail_qp_at[{k}].auv", failure.auv)
            if failure.period >= self.n_periods:
                raise InvalidField(
                    f"faults.numerical.fail_qp_at[{k}].period",
                    f"{failure.period}; allowed: 0..{self.n_periods - 1} (n_periods)",
                )
