"""Euler–Lagrange and Euler–Poincaré equations of motion built by automatic differentiation.

Two builders turn a symbolic Lagrangian into ``casadi.Function``s with named inputs and
outputs; nothing is expanded by hand (equations.md §7–8).

``LagrangianSystem`` — generalised coordinates ``q`` (lecture eqs. 23–38):

    d/dt ∂L/∂q' − ∂L/∂q = B(q) u − D(q) q' + Q(q, q', u, p) + J(q)ᵀ λ          (32)
    M(q) q'' + C(q, q') q' + G(q) = B u − D q' + Q + Jᵀ λ                      (38)

with ``M = ∂²L/∂q'²``, ``C`` from the Christoffel symbols of ``M`` and ``G = −∂L/∂q`` at
``q' = 0`` (``= ∇V`` for ``L = T − V``). The forward dynamics use the general identity
``M q'' = rhs − (∂²L/∂q'∂q) q' + ∂L/∂q``, so a Lagrangian that is not of the form
``½ q'ᵀ M(q) q' − V(q)`` (gyroscopic terms linear in ``q'``) is handled too.

``EulerPoincareSystem`` — configuration ``SO(3) × shape space`` with a reduced Lagrangian
``ℓ(Om, s, s')`` that does not depend on the attitude (thesis eqs. 61–69):

    d/dt ∂ℓ/∂Om = ∂ℓ/∂Om × Om + τ                  (63, Euler–Poincaré; τ body-frame moment)
    d/dt ∂ℓ/∂s' − ∂ℓ/∂s = Q_s                       (64–65, 67–69; Euler–Lagrange on shape)
    R' = R Om^   or   q' = ½ q ⊗ (0, Om)             (34; equations.md §1)

Both produce the standard ODE contract ``ode(x, u, p) -> xdot`` (equations.md §0).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca

from dynamics.attitude import Attitude
from dynamics.errors import DimensionError, ModelParameterError
from dynamics.quaternion import quat_kinematics, quat_to_rot
from dynamics.so3 import hat, vee

__all__ = [
    "Attitude",
    "EulerPoincareSystem",
    "LagrangianSystem",
    "christoffel_coriolis",
]


def _empty() -> ca.SX:
    return ca.SX(0, 1)


def _require_symbol(x: ca.SX, name: str) -> None:
    if not isinstance(x, ca.SX):
        raise DimensionError(f"{name}: expected a casadi.SX column of symbols, got {type(x)}")
    if x.size2() != 1 and x.numel() > 0:
        raise DimensionError(f"{name}: expected a column vector, got shape {x.shape}")
    if x.numel() > 0 and not x.is_valid_input():
        raise ModelParameterError(
            f"{name} must be purely symbolic (built with casadi.SX.sym / vertcat of symbols), "
            "not an expression"
        )


def _require_shape(x: ca.SX | None, shape: tuple[int, int], name: str) -> None:
    if x is None:
        return
    if not isinstance(x, ca.SX):
        raise DimensionError(f"{name}: expected a casadi.SX expression, got {type(x)}")
    if x.shape != shape:
        raise DimensionError(f"{name}: expected shape {shape}, got {x.shape}")


def _require_independent(
    expr: ca.SX, allowed: Sequence[ca.SX], name: str, hint: str
) -> None:
    """Raise if ``expr`` depends on a free symbol outside ``allowed``."""
    args = [a for a in allowed if a is not None and a.numel() > 0]
    free = [str(s) for s in ca.symvar(expr) if not any(ca.depends_on(s, a) for a in args)]
    if free:
        raise ModelParameterError(f"{name} depends on unknown symbols {free}; {hint}")


def _solve_spd(M: ca.SX, rhs: ca.SX) -> ca.SX:
    """``M⁻¹ rhs`` for a small symbolic symmetric positive-definite ``M``."""
    return ca.solve(M, rhs)


def christoffel_coriolis(M: ca.SX, q: ca.SX, qdot: ca.SX) -> ca.SX:
    """Coriolis/centrifugal matrix from the Christoffel symbols of ``M(q)`` (equations.md §8).

    ``C_kj = Σ_i ½ (∂M_kj/∂q_i + ∂M_ki/∂q_j − ∂M_ij/∂q_k) q'_i`` (lecture eq. 37–38),
    evaluated term by term: the first sum is ``Ṁ = Σ_i ∂M/∂q_i q'_i``, the second is
    ``∂(M q')/∂q`` with ``q'`` held, the third is its transpose (``M`` symmetric).
    """
    n = q.numel()
    mdot = ca.reshape(ca.jtimes(ca.reshape(M, n * n, 1), q, qdot), n, n)
    jmq = ca.jacobian(ca.mtimes(M, qdot), q)  # [k, j] = Σ_i ∂M_ki/∂q_j q'_i
    return 0.5 * (mdot + jmq - jmq.T)


@dataclass(frozen=True, eq=False)
class LagrangianSystem:
    """Mechanical system in generalised coordinates, from its Lagrangian (equations.md §8).

    Attributes:
        q: generalised coordinates, SX column of symbols (n).
        qdot: generalised velocities, SX column of symbols (n).
        lagrangian: scalar SX ``L(q, q', p)`` [J].
        u: control input symbols (nu, may be empty).
        p: parameter symbols (np, may be empty); may appear anywhere.
        input_matrix: ``B(q, p)`` (n x nu); ``None`` means the identity when ``nu == n``
            and no input when ``nu == 0``.
        damping: viscous damping matrix ``D(q, p)`` (n x n); the force is ``−D q'``.
        generalized_force: extra non-conservative force ``Q(q, q', u, p)`` (n).
        constraint_jacobian: ``J(q)`` (m x n) of holonomic/velocity constraints ``J q' = 0``;
            the constraint force is ``Jᵀ λ``.
        coordinate_names: one name per coordinate (default ``q0, q1, …``).
    """

    q: ca.SX
    qdot: ca.SX
    lagrangian: ca.SX
    u: ca.SX = field(default_factory=_empty)
    p: ca.SX = field(default_factory=_empty)
    input_matrix: ca.SX | None = None
    damping: ca.SX | None = None
    generalized_force: ca.SX | None = None
    constraint_jacobian: ca.SX | None = None
    coordinate_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("q", "qdot", "u", "p"):
            _require_symbol(getattr(self, name), f"LagrangianSystem.{name}")
        n = self.q.numel()
        if n == 0:
            raise DimensionError("LagrangianSystem.q: at least one coordinate is required")
        if self.qdot.numel() != n:
            raise DimensionError(
                f"LagrangianSystem.qdot has {self.qdot.numel()} entries but q has {n}; "
                "give one velocity per coordinate"
            )
        _require_shape(self.lagrangian, (1, 1), "LagrangianSystem.lagrangian")
        nu = self.u.numel()
        if self.input_matrix is None and nu not in (0, n):
            raise DimensionError(
                f"LagrangianSystem: u has {nu} entries and q has {n}; give input_matrix "
                f"B (shape ({n}, {nu})) to map inputs to generalised forces"
            )
        _require_shape(self.input_matrix, (n, nu), "LagrangianSystem.input_matrix")
        _require_shape(self.damping, (n, n), "LagrangianSystem.damping")
        _require_shape(self.generalized_force, (n, 1), "LagrangianSystem.generalized_force")
        if self.constraint_jacobian is not None:
            if self.constraint_jacobian.size2() != n:
                raise DimensionError(
                    "LagrangianSystem.constraint_jacobian: expected shape (m, "
                    f"{n}), got {self.constraint_jacobian.shape}"
                )
            _require_independent(
                self.constraint_jacobian, [self.q, self.p], "constraint_jacobian",
                "J may depend on q and p only",
            )
        if self.coordinate_names and len(self.coordinate_names) != n:
            raise DimensionError(
                f"coordinate_names has {len(self.coordinate_names)} names for {n} coordinates"
            )
        hint = "declare every symbol as q, qdot, u or p"
        _require_independent(
            self.lagrangian, [self.q, self.qdot, self.p], "lagrangian",
            "L may depend on q, qdot and p only",
        )
        for name in ("input_matrix", "damping"):
            expr = getattr(self, name)
            if expr is not None:
                _require_independent(expr, [self.q, self.p], name, "it may depend on q, p only")
        if self.generalized_force is not None:
            _require_independent(
                self.generalized_force, [self.q, self.qdot, self.u, self.p],
                "generalized_force", hint,
            )

    # ----------------------------------------------------------------- layout
    @property
    def n(self) -> int:
        """Number of generalised coordinates."""
        return int(self.q.numel())

    @property
    def n_constraints(self) -> int:
        """Number of constraint rows ``m`` (size of ``λ``)."""
        return 0 if self.constraint_jacobian is None else int(self.constraint_jacobian.size1())

    @property
    def names(self) -> tuple[str, ...]:
        """Coordinate names."""
        return self.coordinate_names or tuple(f"q{i}" for i in range(self.n))

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the state entries ``x = [q, q']``."""
        return self.names + tuple(f"{s}_dot" for s in self.names)

    @property
    def state_layout(self) -> tuple[tuple[str, int], ...]:
        """``(name, size)`` of the state slices: ``q`` then ``qdot``."""
        return (("q", self.n), ("qdot", self.n))

    # ------------------------------------------------------------- expressions
    @cached_property
    def _lam(self) -> ca.SX:
        return ca.SX.sym("lam", self.n_constraints)

    @cached_property
    def _mass(self) -> ca.SX:
        return ca.hessian(self.lagrangian, self.qdot)[0]

    @cached_property
    def _momentum(self) -> ca.SX:
        return ca.gradient(self.lagrangian, self.qdot)

    @cached_property
    def _bias(self) -> ca.SX:
        """``h = (∂²L/∂q'∂q) q' − ∂L/∂q``; equals ``C q' + G`` for ``L = T − V``."""
        dpdq = ca.jacobian(self._momentum, self.q)
        return ca.mtimes(dpdq, self.qdot) - ca.gradient(self.lagrangian, self.q)

    @cached_property
    def _applied(self) -> ca.SX:
        """Non-conservative generalised force ``B u − D q' + Q`` (without ``Jᵀλ``)."""
        f = ca.SX.zeros(self.n, 1)
        if self.u.numel() > 0:
            B = self.input_matrix if self.input_matrix is not None else ca.SX.eye(self.n)
            f += ca.mtimes(B, self.u)
        if self.damping is not None:
            f -= ca.mtimes(self.damping, self.qdot)
        if self.generalized_force is not None:
            f += self.generalized_force
        return f

    @cached_property
    def _qddot_given_lambda(self) -> ca.SX:
        rhs = self._applied - self._bias
        Jc = self.constraint_jacobian
        if Jc is not None and Jc.size1() > 0:
            rhs += ca.mtimes(Jc.T, self._lam)
        return _solve_spd(self._mass, rhs)

    @cached_property
    def _constrained(self) -> tuple[ca.SX, ca.SX]:
        """Solve ``[M, −Jᵀ; J, 0] [q''; λ] = [rhs; −J' q']`` (index-1 form of ``J q' = 0``)."""
        Jc = self.constraint_jacobian
        if Jc is None or Jc.size1() == 0:
            return self._qddot_given_lambda, ca.SX(0, 1)
        m = self.n_constraints
        jdot = ca.reshape(ca.jtimes(ca.reshape(Jc, m * self.n, 1), self.q, self.qdot), m, self.n)
        kkt = ca.vertcat(
            ca.horzcat(self._mass, -Jc.T), ca.horzcat(Jc, ca.SX.zeros(m, m))
        )
        rhs = ca.vertcat(self._applied - self._bias, -ca.mtimes(jdot, self.qdot))
        sol = ca.solve(kkt, rhs)
        return sol[: self.n], sol[self.n :]

    # --------------------------------------------------------------- functions
    @cached_property
    def mass_matrix(self) -> ca.Function:
        """``M(q, p) = ∂²L/∂q'²`` (lecture eq. 33); inputs ``q, p``, output ``M``."""
        if ca.depends_on(self._mass, self.qdot):
            raise ModelParameterError(
                "the Hessian of L in qdot depends on qdot: L is not quadratic in the velocities,"
                " so M(q) is not defined (use forward_dynamics, which handles general L)"
            )
        return ca.Function("M", [self.q, self.p], [self._mass], ["q", "p"], ["M"])

    @cached_property
    def coriolis(self) -> ca.Function:
        """``C(q, q', p)`` from the Christoffel symbols of ``M`` (lecture eq. 37–38)."""
        C = christoffel_coriolis(self._mass, self.q, self.qdot)
        _ = self.mass_matrix  # raises if M depends on q'
        return ca.Function("C", [self.q, self.qdot, self.p], [C], ["q", "qdot", "p"], ["C"])

    @cached_property
    def gravity(self) -> ca.Function:
        """``G(q, p) = −∂L/∂q`` at ``q' = 0`` (``= ∇V``, lecture eq. 34)."""
        G = ca.substitute(-ca.gradient(self.lagrangian, self.q), self.qdot, ca.SX.zeros(self.n))
        return ca.Function("G", [self.q, self.p], [G], ["q", "p"], ["G"])

    @cached_property
    def bias(self) -> ca.Function:
        """``h(q, q', p) = (∂²L/∂q'∂q) q' − ∂L/∂q`` (``= C q' + G`` for ``L = T − V``)."""
        return ca.Function(
            "h", [self.q, self.qdot, self.p], [self._bias], ["q", "qdot", "p"], ["h"]
        )

    @cached_property
    def energy(self) -> ca.Function:
        """Jacobi integral ``E = (∂L/∂q')ᵀ q' − L`` [J] (``T + V`` for ``L = T − V``)."""
        E = ca.dot(self._momentum, self.qdot) - self.lagrangian
        x = ca.vertcat(self.q, self.qdot)
        return ca.Function("energy", [x, self.p], [E], ["x", "p"], ["E"])

    @cached_property
    def forward_dynamics(self) -> ca.Function:
        """``q'' = M⁻¹ (B u − C q' − G − D q' + Q + Jᵀ λ)`` with ``λ`` given (eq. 38).

        Inputs ``q, qdot, u, p, lam`` (``lam`` has size m, possibly 0); output ``qddot``.
        """
        return ca.Function(
            "forward_dynamics",
            [self.q, self.qdot, self.u, self.p, self._lam],
            [self._qddot_given_lambda],
            ["q", "qdot", "u", "p", "lam"],
            ["qddot"],
        )

    @cached_property
    def constrained_dynamics(self) -> ca.Function:
        """``q''`` and the multiplier ``λ`` that keep ``J(q) q' = 0`` (index-1 KKT form).

        Inputs ``q, qdot, u, p``; outputs ``qddot, lam``. Without constraints ``lam`` is empty.
        """
        qdd, lam = self._constrained
        return ca.Function(
            "constrained_dynamics",
            [self.q, self.qdot, self.u, self.p],
            [qdd, lam],
            ["q", "qdot", "u", "p"],
            ["qddot", "lam"],
        )

    @cached_property
    def ode(self) -> ca.Function:
        """``ode(x, u, p) -> xdot`` with ``x = [q, q']``; constraints enforced via ``λ(x, u)``."""
        qdd, _ = self._constrained
        x = ca.vertcat(self.q, self.qdot)
        xdot = ca.vertcat(self.qdot, qdd)
        return ca.Function("ode", [x, self.u, self.p], [xdot], ["x", "u", "p"], ["xdot"])


@dataclass(frozen=True, eq=False)
class EulerPoincareSystem:
    """Rigid base body on SO(3) with internal shape coordinates (thesis eqs. 61–69).

    The reduced Lagrangian ``ℓ(Om, s, s', p)`` (kinetic energy of base plus internal bodies,
    minus any potential of the shape alone) must not depend on the attitude. An
    attitude-dependent potential ``V(R, s, p)`` goes into ``potential`` (written with the
    symbol ``rotation``): its moment ``M_V = vee((∂V/∂R)ᵀ R − Rᵀ ∂V/∂R)`` (thesis eq. 49 with
    the sign of equations.md §3) is added to ``τ``, ``−∂V/∂s`` to ``Q_s`` and ``V`` to the
    energy. Alternatively give the moment itself in ``body_moment``.

    State ``x = [attitude, Om, s_kept, s']`` where ``s_kept`` omits the ``cyclic``
    coordinates (those ``ℓ`` does not depend on, e.g. rotor angles). The generalised
    velocity is ``v = (Om, s')`` and ``M = ∂²ℓ/∂v²`` is the mass matrix (thesis eq. 78).

    Attributes:
        omega: body angular velocity symbols (3) [rad/s], body frame.
        shape: shape coordinate symbols (k).
        shape_rate: shape velocity symbols (k).
        lagrangian: scalar SX ``ℓ(Om, s, s', p)`` [J].
        u: control symbols (may be empty).
        p: parameter symbols (may be empty).
        body_moment: external moment ``τ`` on the system, body frame (3) [N m]; may depend
            on ``omega, shape, shape_rate, u, p`` and ``rotation``.
        shape_force: generalised force ``Q_s`` on the shape coordinates (k) [N m or N];
            may depend on ``omega, shape, shape_rate, u, p``.
        potential: scalar ``V(R, s, p)`` [J] that breaks the SO(3) symmetry (gravity);
            may depend on ``rotation``, ``shape`` and ``p``.
        rotation: 3x3 SX symbol standing for ``R`` (body → inertial) inside
            ``body_moment`` and ``potential``.
        cyclic: indices of shape coordinates dropped from the state (``ℓ`` must not depend
            on them).
        attitude: attitude parameterisation in the state.
        shape_names: names of the shape coordinates (default ``s0, s1, …``).
    """

    omega: ca.SX
    shape: ca.SX
    shape_rate: ca.SX
    lagrangian: ca.SX
    u: ca.SX = field(default_factory=_empty)
    p: ca.SX = field(default_factory=_empty)
    body_moment: ca.SX | None = None
    shape_force: ca.SX | None = None
    potential: ca.SX | None = None
    rotation: ca.SX | None = None
    cyclic: tuple[int, ...] = ()
    attitude: Attitude = Attitude.QUATERNION
    shape_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("omega", "shape", "shape_rate", "u", "p"):
            _require_symbol(getattr(self, name), f"EulerPoincareSystem.{name}")
        if self.omega.numel() != 3:
            raise DimensionError(
                f"EulerPoincareSystem.omega must have 3 entries, got {self.omega.numel()}"
            )
        k = self.shape.numel()
        if self.shape_rate.numel() != k:
            raise DimensionError(
                f"EulerPoincareSystem.shape_rate has {self.shape_rate.numel()} entries but "
                f"shape has {k}; give one rate per shape coordinate"
            )
        if not isinstance(self.attitude, Attitude):
            raise ModelParameterError(
                f"attitude = {self.attitude!r}; use Attitude.QUATERNION or "
                "Attitude.ROTATION_MATRIX"
            )
        _require_shape(self.lagrangian, (1, 1), "EulerPoincareSystem.lagrangian")
        _require_shape(self.body_moment, (3, 1), "EulerPoincareSystem.body_moment")
        _require_shape(self.shape_force, (k, 1), "EulerPoincareSystem.shape_force")
        _require_shape(self.potential, (1, 1), "EulerPoincareSystem.potential")
        if self.rotation is not None:
            _require_shape(self.rotation, (3, 3), "EulerPoincareSystem.rotation")
            if not ca.vec(self.rotation).is_valid_input():
                raise ModelParameterError("EulerPoincareSystem.rotation must be a 3x3 SX symbol")
        if self.shape_names and len(self.shape_names) != k:
            raise DimensionError(f"shape_names has {len(self.shape_names)} names for {k} coords")
        if len(set(self.cyclic)) != len(self.cyclic) or any(
            not 0 <= i < k for i in self.cyclic
        ):
            raise ModelParameterError(
                f"cyclic = {self.cyclic}: indices must be distinct and in [0, {k})"
            )
        base = [self.omega, self.shape, self.shape_rate, self.p]
        _require_independent(
            self.lagrangian, base, "lagrangian",
            "the reduced Lagrangian may depend on omega, shape, shape_rate and p only "
            "(attitude-dependent potentials go into potential or body_moment)",
        )
        rot = [] if self.rotation is None else [ca.vec(self.rotation)]
        if self.potential is not None:
            _require_independent(
                self.potential, [self.shape, self.p, *rot], "potential",
                "V may depend on rotation, shape and p only",
            )
        if self.body_moment is not None:
            _require_independent(
                self.body_moment, [*base, self.u, *rot], "body_moment",
                "declare every symbol as omega, shape, shape_rate, u, p or rotation",
            )
        if self.shape_force is not None:
            _require_independent(
                self.shape_force, [*base, self.u], "shape_force",
                "declare every symbol as omega, shape, shape_rate, u or p",
            )
        for i in self.cyclic:
            if any(
                e is not None and ca.depends_on(e, self.shape[i])
                for e in (self.lagrangian, self.shape_force, self.body_moment, self.potential)
            ):
                raise ModelParameterError(
                    f"shape coordinate {i} ({self.names[i]}) is declared cyclic but the "
                    "Lagrangian or shape force depends on it; keep it in the state"
                )

    # ----------------------------------------------------------------- layout
    @property
    def n_shape(self) -> int:
        """Number of shape coordinates ``k``."""
        return int(self.shape.numel())

    @property
    def names(self) -> tuple[str, ...]:
        """Shape coordinate names."""
        return self.shape_names or tuple(f"s{i}" for i in range(self.n_shape))

    @property
    def kept(self) -> tuple[int, ...]:
        """Indices of the shape coordinates kept in the state."""
        return tuple(i for i in range(self.n_shape) if i not in self.cyclic)

    @property
    def state_layout(self) -> tuple[tuple[str, int], ...]:
        """``(name, size)`` of the state slices."""
        return (
            (self.attitude.state_name, self.attitude.size),
            ("omega", 3),
            ("shape", len(self.kept)),
            ("shape_rate", self.n_shape),
        )

    @property
    def nx(self) -> int:
        """State dimension."""
        return sum(s for _, s in self.state_layout)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of every state entry."""
        att = (
            ("qw", "qx", "qy", "qz")
            if self.attitude is Attitude.QUATERNION
            else tuple(f"R{r}{c}" for c in range(3) for r in range(3))
        )
        return (
            att
            + ("omega_x", "omega_y", "omega_z")
            + tuple(self.names[i] for i in self.kept)
            + tuple(f"{s}_dot" for s in self.names)
        )

    def state_slice(self, name: str) -> slice:
        """Slice of the state slice called ``name`` (see ``state_layout``)."""
        start = 0
        for key, size in self.state_layout:
            if key == name:
                return slice(start, start + size)
            start += size
        raise KeyError(f"no state slice {name!r}; valid: {[k for k, _ in self.state_layout]}")

    # ------------------------------------------------------------- expressions
    @cached_property
    def _att(self) -> ca.SX:
        return ca.SX.sym(self.attitude.state_name, self.attitude.size)

    @cached_property
    def x(self) -> ca.SX:
        """State symbol ``[attitude, Om, s_kept, s']`` used by every state-based Function."""
        kept = ca.vertcat(*[self.shape[i] for i in self.kept]) if self.kept else ca.SX(0, 1)
        return ca.vertcat(self._att, self.omega, kept, self.shape_rate)

    @cached_property
    def _R_of_x(self) -> ca.SX:
        """Rotation matrix from the attitude state (a quaternion is normalised first)."""
        if self.attitude is Attitude.QUATERNION:
            q = self._att / ca.norm_2(self._att)
            return quat_to_rot(q)
        return ca.reshape(self._att, 3, 3)

    @cached_property
    def _v(self) -> ca.SX:
        return ca.vertcat(self.omega, self.shape_rate)

    @cached_property
    def _mom(self) -> ca.SX:
        return ca.gradient(self.lagrangian, self._v)

    @cached_property
    def _mass(self) -> ca.SX:
        return ca.jacobian(self._mom, self._v)

    def _at_state(self, expr: ca.SX) -> ca.SX:
        """Replace the ``rotation`` symbol by ``R`` of the attitude state."""
        if self.rotation is None:
            return expr
        return ca.substitute(expr, ca.vec(self.rotation), ca.vec(self._R_of_x))

    @cached_property
    def _V(self) -> ca.SX:
        return ca.SX(0) if self.potential is None else self.potential

    @cached_property
    def _potential_moment(self) -> ca.SX:
        """``M_V = vee((∂V/∂R)ᵀ R − Rᵀ ∂V/∂R)`` (thesis eq. 49, equations.md §3 sign)."""
        if self.potential is None or self.rotation is None:
            return ca.SX.zeros(3, 1)
        R = self.rotation
        dVdR = ca.reshape(ca.gradient(self.potential, ca.vec(R)), 3, 3)
        return vee(ca.mtimes(dVdR.T, R) - ca.mtimes(R.T, dVdR))

    @cached_property
    def _rhs(self) -> ca.SX:
        """``rhs`` of ``M v' = rhs`` (thesis eqs. 63-65, 67-69)."""
        Pi = self._mom[:3]
        tau = ca.SX.zeros(3, 1) if self.body_moment is None else self.body_moment
        tau = self._at_state(tau + self._potential_moment)
        Qs = ca.SX.zeros(self.n_shape, 1) if self.shape_force is None else self.shape_force
        Qs = Qs - self._at_state(ca.gradient(self._V, self.shape))
        rhs = ca.vertcat(
            ca.cross(Pi, self.omega) + tau,
            ca.gradient(self.lagrangian, self.shape) + Qs,
        )
        # d/dt ∂ℓ/∂v = M v' + (∂(∂ℓ/∂v)/∂s) s'
        return rhs - ca.mtimes(ca.jacobian(self._mom, self.shape), self.shape_rate)

    @cached_property
    def _vdot(self) -> ca.SX:
        return _solve_spd(self._mass, self._rhs)

    @cached_property
    def _attitude_rate(self) -> ca.SX:
        if self.attitude is Attitude.QUATERNION:
            return quat_kinematics(self._att, self.omega)
        R = ca.reshape(self._att, 3, 3)
        return ca.vec(ca.mtimes(R, hat(self.omega)))

    # --------------------------------------------------------------- functions
    @cached_property
    def mass_matrix(self) -> ca.Function:
        """``M(s, p) = ∂²ℓ/∂v²``, ``v = (Om, s')`` (thesis eq. 78); inputs ``shape, p``."""
        if ca.depends_on(self._mass, self._v):
            raise ModelParameterError(
                "the Hessian of the reduced Lagrangian depends on the velocities: ℓ is not "
                "quadratic in (omega, shape_rate), so no constant-in-velocity M exists"
            )
        return ca.Function("M", [self.shape, self.p], [self._mass], ["shape", "p"], ["M"])

    @cached_property
    def momenta(self) -> ca.Function:
        """Body angular momentum ``Π = ∂ℓ/∂Om`` (body frame), inertial ``R Π`` and the shape
        momenta ``p_s = ∂ℓ/∂s'`` (thesis eqs. 63–66); inputs ``x, p``."""
        Pi = self._mom[:3]
        return ca.Function(
            "momenta",
            [self.x, self.p],
            [Pi, ca.mtimes(self._R_of_x, Pi), self._mom[3:]],
            ["x", "p"],
            ["Pi_body", "Pi_inertial", "p_shape"],
        )

    @cached_property
    def energy(self) -> ca.Function:
        """Energy ``E = (∂ℓ/∂v)ᵀ v − ℓ + V`` [J] (``T + V`` for ``ℓ = T``); inputs ``x, p``."""
        E = ca.dot(self._mom, self._v) - self.lagrangian + self._at_state(self._V)
        return ca.Function("energy", [self.x, self.p], [E], ["x", "p"], ["E"])

    @cached_property
    def rotation_matrix(self) -> ca.Function:
        """``R`` (body → inertial) from the state; quaternions are normalised first."""
        return ca.Function("R", [self.x], [self._R_of_x], ["x"], ["R"])

    @cached_property
    def rhs(self) -> ca.Function:
        """Right-hand side of ``M(s) v' = rhs``: ``[Π × Om + τ + M_V; ∂ℓ/∂s − ∂V/∂s + Q_s]
        − (∂²ℓ/∂v∂s) s'`` (thesis eqs. 63-69); inputs ``x, u, p``, output ``rhs``."""
        return ca.Function("rhs", [self.x, self.u, self.p], [self._rhs], ["x", "u", "p"], ["rhs"])

    @cached_property
    def velocity_rate(self) -> ca.Function:
        """``v' = (Om', s'')`` solved from ``M v' = rhs`` (eqs. 63–65); inputs ``x, u, p``."""
        return ca.Function(
            "velocity_rate", [self.x, self.u, self.p], [self._vdot], ["x", "u", "p"], ["vdot"]
        )

    @cached_property
    def ode(self) -> ca.Function:
        """``ode(x, u, p) -> xdot``: attitude kinematics, Euler–Poincaré and shape dynamics."""
        kept_rates = (
            ca.vertcat(*[self.shape_rate[i] for i in self.kept]) if self.kept else ca.SX(0, 1)
        )
        xdot = ca.vertcat(self._attitude_rate, self._vdot[:3], kept_rates, self._vdot[3:])
        return ca.Function("ode", [self.x, self.u, self.p], [xdot], ["x", "u", "p"], ["xdot"])
