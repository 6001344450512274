"""Vehicle parameters: a typed, validated, immutable structure and the shipped presets.

The 5-DOF model (roll removed) of eqs. (1)-(4) of Zhang et al. (2023) is fully described
by a :class:`VehicleParameters`: rigid-body mass and inertia, diagonal added mass, diagonal
linear and quadratic damping, weight, buoyancy and the metacentric offset. The total
inertia matrix is ``M = diag(m + X_a, m + Y_a, m + Z_a, I_y + M_a, I_z + N_a)``.

Presets
-------
``torpedo``
    The default of docs/decisions.md "Vehicle": M* = diag(215, 265, 265, 80, 80),
    D_lin = diag(70, 100, 100, 50, 50), D_quad = diag(100, 200, 200, 100, 100), m = 185 kg,
    W = B (CG = CB, so g = 0, as the paper assumes below eq. (34)). The notes give only the
    rotational totals (80 kg m^2); in 5 DOF the rotational added-mass Coriolis terms act
    in roll only, so the split between rigid and added inertia is immaterial and the
    preset stores it all as rigid-body inertia.
``remus100``
    See :func:`remus100`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

Vec5 = tuple[float, float, float, float, float]
CoriolisForm = Literal["omega", "m2c"]

#: Index layout of :meth:`VehicleParameters.packed` (read by the compiled kernels).
PACK_MASS = 0
PACK_INERTIA = slice(1, 6)
PACK_DLIN = slice(6, 11)
PACK_DQUAD = slice(11, 16)
PACK_ADDED = slice(16, 21)
PACK_WEIGHT = 21
PACK_BUOYANCY = 22
PACK_BG_Z = 23
PACK_MUNK = 24
PACK_SIZE = 25


def _vec5(name: str, value: object, *, positive: bool, allow_zero: bool) -> Vec5:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (5,):
        raise ValueError(f"{name}: expected 5 values (u, v, w, q, r), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every value must be finite, got {arr.tolist()}")
    if positive:
        bad = arr < 0 if allow_zero else arr <= 0
        if np.any(bad):
            need = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{name}: every value must be {need}, got {arr.tolist()}")
    return (float(arr[0]), float(arr[1]), float(arr[2]), float(arr[3]), float(arr[4]))


def _tuple5(arr: NDArray[np.float64]) -> Vec5:
    return (float(arr[0]), float(arr[1]), float(arr[2]), float(arr[3]), float(arr[4]))


@dataclass(frozen=True)
class VehicleParameters:
    """Physical parameters of one 5-DOF AUV (eq. (2); roll removed, docs/decisions.md "Vehicle").

    All vectors are ordered ``(u, v, w, q, r)``. Instances are immutable and validated on
    construction; use :meth:`with_changes` or :meth:`scaled` to derive new ones.
    """

    name: str
    """Human-readable name of the parameter set."""
    mass: float
    """Rigid-body mass m [kg]; the translational Coriolis terms m S(omega) use it."""
    inertia: tuple[float, float]
    """Rigid-body moments of inertia (I_y, I_z) [kg m^2]."""
    added_mass: Vec5
    """Added mass (-X_udot, -Y_vdot, -Z_wdot, -M_qdot, -N_rdot) [kg, kg m^2], >= 0."""
    linear_damping: Vec5
    """Diagonal linear damping D_lin [N s/m, N m s/rad], >= 0."""
    quadratic_damping: Vec5
    """Diagonal quadratic damping D_quad (D(nu) = D_lin + D_quad |nu|), >= 0."""
    weight: float = 0.0
    """Weight W = m g [N]. 0 together with ``buoyancy`` 0 means neutrally buoyant, g = 0."""
    buoyancy: float = 0.0
    """Buoyancy B [N]."""
    bg_z: float = 0.0
    """Vertical distance of the centre of gravity below the centre of buoyancy [m]."""
    munk_moment: bool = False
    """Keep the added-mass Munk moments of C_A (off: they destabilise; docs/decisions.md
    "Vehicle")."""
    coriolis_form: CoriolisForm = "omega"
    """Parametrisation of C_RB used when C is frozen inside a prediction (docs/decisions.md
    "Vehicle": the omega form)."""
    sources: str = field(default="", compare=False)
    """Where the numbers come from."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError("name: expected a non-empty string")
        for fname in ("mass",):
            val = float(getattr(self, fname))
            if not math.isfinite(val) or val <= 0:
                raise ValueError(f"{fname}: expected a finite value > 0, got {val}")
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape != (2,) or not np.all(np.isfinite(inertia)) or np.any(inertia <= 0):
            raise ValueError(
                f"inertia: expected two finite values > 0 (I_y, I_z), got {self.inertia}"
            )
        object.__setattr__(self, "inertia", (float(inertia[0]), float(inertia[1])))
        for fname in ("added_mass", "linear_damping", "quadratic_damping"):
            object.__setattr__(
                self, fname, _vec5(fname, getattr(self, fname), positive=True, allow_zero=True)
            )
        for fname in ("weight", "buoyancy", "bg_z"):
            val = float(getattr(self, fname))
            if not math.isfinite(val):
                raise ValueError(f"{fname}: expected a finite value, got {val}")
            object.__setattr__(self, fname, val)
        if self.weight < 0 or self.buoyancy < 0:
            raise ValueError(
                f"weight, buoyancy: expected values >= 0, got {self.weight}, {self.buoyancy}"
            )
        if self.coriolis_form not in ("omega", "m2c"):
            raise ValueError(
                f"coriolis_form: expected 'omega' or 'm2c', got {self.coriolis_form!r}"
            )

    # -- derived quantities -------------------------------------------------------------
    @property
    def inertia_diagonal(self) -> NDArray[np.float64]:
        """Diagonal of the total inertia matrix M (rigid body plus added mass)."""
        m = self.mass
        a = self.added_mass
        return np.array(
            [m + a[0], m + a[1], m + a[2], self.inertia[0] + a[3], self.inertia[1] + a[4]]
        )

    def packed(self) -> NDArray[np.float64]:
        """Flat float array read by the compiled kernels (layout ``PACK_*`` above)."""
        out = np.zeros(PACK_SIZE)
        out[PACK_MASS] = self.mass
        out[PACK_INERTIA] = self.inertia_diagonal
        out[PACK_DLIN] = self.linear_damping
        out[PACK_DQUAD] = self.quadratic_damping
        out[PACK_ADDED] = self.added_mass
        out[PACK_WEIGHT] = self.weight
        out[PACK_BUOYANCY] = self.buoyancy
        out[PACK_BG_Z] = self.bg_z
        out[PACK_MUNK] = 1.0 if self.munk_moment else 0.0
        return out

    def with_changes(self, **changes: object) -> VehicleParameters:
        """Return a copy with some fields replaced (validated again)."""
        valid = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - valid)
        if unknown:
            raise ValueError(f"unknown vehicle parameter(s) {unknown}; valid: {sorted(valid)}")
        return replace(self, **changes)  # type: ignore[arg-type]

    def scaled(
        self,
        inertia: float = 1.0,
        coriolis: float = 1.0,
        damping: float = 1.0,
    ) -> VehicleParameters:
        """Scale M, C and D (Section 4: the plant is 80 % of the nominal model).

        C is built from the masses, so a common ``inertia == coriolis`` scale scales the
        masses; different scales for M and C cannot be expressed through masses, and are
        rejected rather than silently approximated.
        """
        for name, s in (("inertia", inertia), ("coriolis", coriolis), ("damping", damping)):
            if not math.isfinite(s) or s <= 0:
                raise ValueError(f"uncertainty.{name}_scale: expected a finite value > 0, got {s}")
        if not math.isclose(inertia, coriolis):
            raise ValueError(
                "uncertainty: inertia_scale and coriolis_scale must be equal "
                f"(C(nu) is built from the masses), got {inertia} and {coriolis}"
            )
        return replace(
            self,
            name=f"{self.name} (M, C x{inertia:g}, D x{damping:g})",
            mass=self.mass * inertia,
            inertia=(self.inertia[0] * inertia, self.inertia[1] * inertia),
            added_mass=tuple(a * inertia for a in self.added_mass),  # type: ignore[arg-type]
            linear_damping=tuple(d * damping for d in self.linear_damping),  # type: ignore[arg-type]
            quadratic_damping=tuple(d * damping for d in self.quadratic_damping),  # type: ignore[arg-type]
        )

    def perturbed(self, rng: np.random.Generator, relative: float) -> VehicleParameters:
        """Independent uniform relative errors within +-``relative`` on every coefficient."""
        if not math.isfinite(relative) or not 0 <= relative < 1:
            raise ValueError(
                f"uncertainty.random_relative: expected 0 <= value < 1, got {relative}"
            )

        def draw(n: int) -> NDArray[np.float64]:
            return 1.0 + rng.uniform(-relative, relative, size=n)

        return replace(
            self,
            name=f"{self.name} (+-{relative:.0%} random)",
            mass=self.mass * float(draw(1)[0]),
            inertia=tuple(float(x) for x in np.asarray(self.inertia) * draw(2)),  # type: ignore[arg-type]
            added_mass=_tuple5(np.asarray(self.added_mass) * draw(5)),
            linear_damping=_tuple5(np.asarray(self.linear_damping) * draw(5)),
            quadratic_damping=_tuple5(np.asarray(self.quadratic_damping) * draw(5)),
        )


def torpedo() -> VehicleParameters:
    """The default fully actuated torpedo AUV (docs/decisions.md "Vehicle")."""
    return VehicleParameters(
        name="torpedo",
        mass=185.0,
        inertia=(80.0, 80.0),
        added_mass=(30.0, 80.0, 80.0, 0.0, 0.0),
        linear_damping=(70.0, 100.0, 100.0, 50.0, 50.0),
        quadratic_damping=(100.0, 200.0, 200.0, 100.0, 100.0),
        weight=1813.0,
        buoyancy=1813.0,
        bg_z=0.0,
        sources=(
            "Pettersen & Egeland style torpedo set used in AUV formation papers; "
            "M* = diag(215, 265, 265, 80, 80), m = 185 kg (docs/decisions.md 'Vehicle')"
        ),
    )


def remus100() -> VehicleParameters:
    """REMUS 100 (Prestero 2001, MIT MSc thesis, Tables 4.1-4.6; as used by Fossen's MSS).

    Rigid body: m = 30.48 kg, I_yy = I_zz = 3.45 kg m^2, W = 299 N, B = 306 N,
    z_g = 1.96 cm below the centre of buoyancy. Added mass: X_udot = -0.93 kg,
    Y_vdot = Z_wdot = -35.5 kg, M_qdot = N_rdot = -4.88 kg m^2. Quadratic drag:
    X_u|u| = -1.62 kg/m, Y_v|v| = Z_w|w| = -131 kg/m, M_q|q| = -188, N_r|r| = -94 kg m^2.
    Prestero's linear terms are lift couplings, not diagonal; the diagonal linear damping
    here follows Fossen's remus100 model, which uses time constants (D_ii = M_ii / T_i
    with T_surge = T_sway = T_heave = 20 s and T_pitch = T_yaw = 1 s). Its thrust is tens of
    newtons, so it needs its own bounds (``remus100_bounds``).
    """
    m = 30.48
    iy = iz = 3.45
    added = (0.93, 35.5, 35.5, 4.88, 4.88)
    mdiag = (m + added[0], m + added[1], m + added[2], iy + added[3], iz + added[4])
    t = (20.0, 20.0, 20.0, 1.0, 1.0)
    return VehicleParameters(
        name="remus100",
        mass=m,
        inertia=(iy, iz),
        added_mass=added,
        linear_damping=tuple(mi / ti for mi, ti in zip(mdiag, t, strict=True)),  # type: ignore[arg-type]
        quadratic_damping=(1.62, 131.0, 131.0, 188.0, 94.0),
        weight=299.0,
        buoyancy=306.0,
        bg_z=0.0196,
        sources=(
            "Prestero (2001) MIT MSc thesis; diagonal linear damping as in Fossen's MSS remus100"
        ),
    )


#: Section 4 bounds of the paper (torpedo) and bounds sized for REMUS 100 (tens of N).
PRESET_BOUNDS: dict[str, dict[str, Vec5]] = {
    "torpedo": {
        "du_v_max": (0.2, 0.1, 0.2, 0.05, 0.05),
        "u_v_max": (1.5, 1.0, 1.0, 0.05, 0.2),
        "du_tau_max": (50.0, 50.0, 100.0, 5.0, 5.0),
        "tau_min": (-200.0, -500.0, -500.0, -7.0, -10.0),
        "tau_max": (300.0, 500.0, 500.0, 7.0, 10.0),
    },
    "remus100": {
        # Max speed 2.5 m/s (Fossen's remus100 docstring); propeller thrust ~ tens of N.
        "du_v_max": (0.2, 0.05, 0.05, 0.05, 0.05),
        "u_v_max": (2.0, 0.3, 0.3, 0.1, 0.2),
        "du_tau_max": (5.0, 5.0, 5.0, 1.0, 1.0),
        "tau_min": (-10.0, -20.0, -20.0, -5.0, -5.0),
        "tau_max": (20.0, 20.0, 20.0, 5.0, 5.0),
    },
}

PRESETS: dict[str, Callable[[], VehicleParameters]] = {"torpedo": torpedo, "remus100": remus100}


def preset(name: str) -> VehicleParameters:
    """Return a shipped vehicle preset by name (``torpedo`` or ``remus100``)."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ValueError(
            f"vehicle.preset: unknown preset {name!r}; expected one of {sorted(PRESETS)}"
        ) from None
