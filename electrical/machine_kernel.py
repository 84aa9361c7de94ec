"""The machine's part of a generated kernel: the abc machine of :mod:`electrical.machine` (docs/model.md
section 4) written as straight-line float source into a function that :mod:`mbs_models.kernels` composes
with the meshes' part (the mesh-kernel generator writes no machine formula of its own).

:class:`MachineSource` writes, into a :class:`mbs_models.codegen.Writer`, at the electrical angle
θ = θ_ref + P q + P Ω t of the rotor coordinate q (θ_ref and P Ω are the kernel's trailing arguments ``th0``
and ``pom``, so one compiled kernel serves every operating point):

* T_em [N·m], eq. (9) from the fluxes: k_t (s_β p_α − s_α p_β), s the Clarke αβ of the stator fluxes, p the
  rotor's turned into the stator frame by θ (:meth:`MachineKernel.torque`);
* the flux rates dψ/dt = v − R i, eq. (6), i = L(θ)⁻¹ψ in the closed form of :meth:`MachineKernel.currents`,
  v = [v_s(t) of the grid, v_r] with the rotor voltages v_r [V] read from an array argument at every call
  (zero: the short-circuited rotor);
* their derivatives for an analytic Jacobian: ∂T/∂θ, ∂T/∂ψ_k, ∂(R i)_k/∂θ and A = R L(θ)⁻¹ = R (G₀ + cos θ G_c
  + sin θ G_s) (:func:`electrical.machine.inverse_inductance_parts`).

Every constant is a literal of :func:`mbs_models.codegen.literal`; ``tests/test_flux_kernel.py`` checks the
emitted values against :class:`electrical.machine.MachineKernel` and the derivatives against differences.
"""
from __future__ import annotations

from mbs_models.codegen import Writer, assemble, literal

from .grid import TWO_PI_3
from .machine import CLARKE_ROWS, cyclic_inverse, inverse_inductance_parts
from .parameters import GeneratorParameters, GridParameters

FLUX_NAMES = ("psa", "psb", "psc", "pra", "prb", "prc")
KIND = "abc_machine"


def emit_stator_voltage(w: Writer, grid: GridParameters, t: str = "t") -> tuple[str, str, str]:
    """Write v_a, v_b, v_c [V] of the grid at time ``t`` (as :func:`electrical.grid.voltage_function`: a balanced
    grid is two cosines and v_c = −v_a − v_b; unbalance and harmonics add their own terms); returns the names."""
    vpk = grid.phase_peak_voltage
    w(f"vx = {literal(grid.angular_frequency)} * {t}")
    if grid.is_balanced:
        w(f"vsa = {literal(vpk)} * cos(vx)")
        w(f"vsb = {literal(vpk)} * cos(vx - {literal(TWO_PI_3)})")
        w("vsc = -vsa - vsb")
        return "vsa", "vsb", "vsc"
    for k, v in enumerate(("vsa", "vsb", "vsc")):
        phase = -k * TWO_PI_3 + grid.phase_shifts[k]
        w(f"{v} = {literal(vpk * grid.phase_amplitudes[k])} * cos(vx + {literal(phase)})")
    for hm in grid.harmonics:
        if hm.amplitude == 0.0:
            continue
        d = float(hm.order) * TWO_PI_3
        w(f"vy = {literal(float(hm.order))} * vx + {literal(hm.phase)}")
        w(f"vsa += {literal(vpk * hm.amplitude)} * cos(vy)")
        w(f"vsb += {literal(vpk * hm.amplitude)} * cos(vy - {literal(d)})")
        w(f"vsc += {literal(vpk * hm.amplitude)} * cos(vy - {literal(2.0 * d)})")
    return "vsa", "vsb", "vsc"


class TorqueSource:
    """T_em's source alone (eq. (9) from the fluxes), from its two constants: the pole pairs P and
    k_t = P c_m [N·m/Wb²]. :class:`MachineSource` adds the flux equations and the derivatives."""

    def __init__(self, pole_pairs: float, kt: float):
        self.pole_pairs, self.kt = float(pole_pairs), float(kt)

    def description(self, theta_ref: float = 0.0, omega_ref: float = 0.0) -> dict:
        """{"kind": "abc_machine", "pole_pairs": P, "kt": k_t [N·m/Wb²], "theta_ref": [rad], "omega_ref": [rad/s],
        "clarke": [k_α, k_β], "source": self}: the data a kernel generator places on the rotor coordinate, with
        this object to write the formulas."""
        return {"kind": KIND, "pole_pairs": self.pole_pairs, "kt": self.kt, "theta_ref": float(theta_ref),
                "omega_ref": float(omega_ref), "clarke": list(CLARKE_ROWS), "source": self}

    # --- source ------------------------------------------------------------------------------------------
    def emit_angle(self, w: Writer, q_rotor: str) -> None:
        """θ = th0 + P q + pom t, with its cosine ``ce`` and sine ``se``."""
        w(f"th_el = th0 + {literal(self.pole_pairs)} * {q_rotor} + pom * t")
        w("ce = cos(th_el)")
        w("se = sin(th_el)")

    def emit_clarke(self, w: Writer, fluxes=FLUX_NAMES) -> None:
        """The αβ of the stator (sa, sb) and rotor (ra, rb) fluxes and the rotor's in the stator frame (pa, pb)."""
        ka, kb = CLARKE_ROWS
        psa, psb, psc, pra, prb, prc = fluxes
        w(f"sa = {literal(ka)} * ({psa} - 0.5 * ({psb} + {psc}))")
        w(f"sb = {literal(kb)} * ({psb} - {psc})")
        w(f"ra = {literal(ka)} * ({pra} - 0.5 * ({prb} + {prc}))")
        w(f"rb = {literal(kb)} * ({prb} - {prc})")
        w("pa = ce * ra - se * rb")
        w("pb = se * ra + ce * rb")

    def emit_torque(self, w: Writer, q_rotor: str, fluxes=FLUX_NAMES) -> str:
        """T_em [N·m] of eq. (9) into ``t_em`` (angle and Clarke rows included); returns its name."""
        self.emit_angle(w, q_rotor)
        self.emit_clarke(w, fluxes)
        w(f"t_em = {literal(self.kt)} * (sb * pa - sa * pb)")
        return "t_em"


class MachineSource(TorqueSource):
    """The abc machine's source fragments (see the module docstring) for one generator and grid, with the
    rotor coordinate's convention ``theta_ref`` [rad, electrical] and ``omega_ref`` [rad/s] of
    θ = θ_ref + P q + P Ω t."""

    def __init__(self, generator: GeneratorParameters, grid: GridParameters | None = None,
                 theta_ref: float = 0.0, omega_ref: float = 0.0):
        self.generator, self.grid = generator, grid
        self.cs, self.cr, self.cm = cyclic_inverse(generator)
        super().__init__(generator.pole_pairs, float(generator.pole_pairs) * self.cm)
        self.theta_ref, self.omega_ref = float(theta_ref), float(omega_ref)
        self.rs, self.rr = float(generator.stator_resistance), float(generator.rotor_resistance)
        self.zs = 1.0 / (3.0 * generator.stator_leakage_inductance)
        self.zr = 1.0 / (3.0 * generator.rotor_leakage_inductance)

    def description(self, theta_ref: float | None = None, omega_ref: float | None = None) -> dict:
        """:meth:`TorqueSource.description` at this machine's θ_ref and Ω (unless given)."""
        return super().description(self.theta_ref if theta_ref is None else theta_ref,
                                   self.omega_ref if omega_ref is None else omega_ref)

    def emit_flux_rates(self, w: Writer, fluxes=FLUX_NAMES, rotor_voltage: str = "vr") -> list[str]:
        """dψ/dt = v − R i [V] of the six fluxes (after :meth:`emit_torque`: uses its angle and αβ rows), with
        the grid's stator voltage and the rotor voltages ``rotor_voltage[0..2]``; returns the six names."""
        self._emit_current_parts(w, fluxes)
        vsa, vsb, vsc = emit_stator_voltage(w, self.grid)
        names = []
        for stem, r, v in (("s", self.rs, (vsa, vsb, vsc)),
                           ("r", self.rr, tuple(f"{rotor_voltage}[{k}]" for k in range(3)))):
            for k, (current, volt) in enumerate(zip(self._emit_phase_currents(w, stem), v)):
                name = f"dps{stem}{k}"
                w(f"{name} = {volt} - {literal(r)} * ({current})")
                names.append(name)
        return names

    def _emit_current_parts(self, w: Writer, fluxes=FLUX_NAMES) -> None:
        """i = L(θ)⁻¹ψ in αβ0 parts (after :meth:`emit_torque`): the stator's (isal, isbe), the rotor's in its
        own frame (iral, irbe) and the zero sequences' currents (zs, zr) [A]."""
        psa, psb, psc, pra, prb, prc = fluxes
        cs, cr, cm = (literal(x) for x in (self.cs, self.cr, self.cm))
        w(f"isal = {cs} * sa - {cm} * pa")
        w(f"isbe = {cs} * sb - {cm} * pb")
        w(f"ipa = {cr} * pa - {cm} * sa")
        w(f"ipb = {cr} * pb - {cm} * sb")
        w("iral = ce * ipa + se * ipb")
        w("irbe = ce * ipb - se * ipa")
        w(f"zs = ({psa} + {psb} + {psc}) * {literal(self.zs)}")
        w(f"zr = ({pra} + {prb} + {prc}) * {literal(self.zr)}")

    @staticmethod
    def _emit_phase_currents(w: Writer, stem: str) -> tuple[str, str, str]:
        """The inverse Clarke rows of one side ('s' or 'r', after :meth:`_emit_current_parts`): the three phase
        currents [A] as expressions."""
        ka, kb = CLARKE_ROWS
        al, be, z = ("isal", "isbe", "zs") if stem == "s" else ("iral", "irbe", "zr")
        w(f"ica{stem} = {literal(ka)} * {al}")
        w(f"icb{stem} = {literal(kb)} * {be}")
        return (f"ica{stem} + {z}", f"-0.5 * ica{stem} + icb{stem} + {z}", f"-0.5 * ica{stem} - icb{stem} + {z}")

    def history_source(self) -> str:
        """Source of ``history(t, q, psa, psb, psc, pra, prb, prc, th0, pom)`` → (T_em [N·m], i_sa, i_sb, i_sc,
        i_ra, i_rb, i_rc [A]) at one instant, θ = th0 + P q + pom t: the same lines as the run's kernel
        (:meth:`emit_torque`, the currents of :meth:`emit_flux_rates`), for the post-processing's series over
        every sample (:func:`compiled_machine_series`)."""
        w = Writer()
        torque = self.emit_torque(w, "q")
        self._emit_current_parts(w)
        currents = [f"ph{stem}{k}" for stem in "sr" for k in range(3)]
        for stem in "sr":
            for k, expression in enumerate(self._emit_phase_currents(w, stem)):
                w(f"ph{stem}{k} = {expression}")
        w("return (" + ", ".join([torque] + currents) + ",)")
        return assemble([], [("history", ["t", "q", *FLUX_NAMES, "th0", "pom"], w.lines)])

    def emit_jacobian_parts(self, w: Writer) -> tuple[str, list[str], list[str], dict[tuple[int, int], str]]:
        """After :meth:`emit_torque` (angle and αβ rows): (∂T/∂θ, [∂T/∂ψ_k], [∂(R i)_k/∂θ], {(k, j): A_kj}) with
        A = R L(θ)⁻¹ [Ω/H], all as names or expressions, θ the electrical angle (multiply by P for ∂/∂q)."""
        ka, kb = CLARKE_ROWS
        kt = literal(self.kt)
        w(f"dt_dth = {kt} * (sb * (-se * ra - ce * rb) - sa * (ce * ra - se * rb))")
        # ∂T/∂(sα, sβ, rα, rβ), then through the Clarke rows to the phases
        w(f"gsa = -{kt} * pb")
        w(f"gsb = {kt} * pa")
        w(f"gra = {kt} * (sb * ce - sa * se)")
        w(f"grb = {kt} * (-sb * se - sa * ce)")
        dt_dpsi = []
        for stem in ("s", "r"):
            w(f"dt{stem}0 = {literal(ka)} * g{stem}a")
            w(f"dt{stem}1 = {literal(-0.5 * ka)} * g{stem}a + {literal(kb)} * g{stem}b")
            w(f"dt{stem}2 = {literal(-0.5 * ka)} * g{stem}a - {literal(kb)} * g{stem}b")
            dt_dpsi += [f"dt{stem}0", f"dt{stem}1", f"dt{stem}2"]
        cm = literal(self.cm)
        # ∂i/∂θ: stator αβ −c_m ∂p/∂θ = c_m (p_β, −p_α); rotor αβ −c_m ∂(R(−θ) s)/∂θ
        w(f"disa = {cm} * pb")
        w(f"disb = -{cm} * pa")
        w(f"dira = -{cm} * (-se * sa + ce * sb)")
        w(f"dirb = {cm} * (ce * sa + se * sb)")
        d_ri = []
        for stem, r in (("s", self.rs), ("r", self.rr)):
            w(f"da{stem} = {literal(r * ka)} * di{stem}a")
            w(f"dh{stem} = {literal(r * kb)} * di{stem}b")
            w(f"dri{stem}0 = da{stem}")
            w(f"dri{stem}1 = -0.5 * da{stem} + dh{stem}")
            w(f"dri{stem}2 = -0.5 * da{stem} - dh{stem}")
            d_ri += [f"dri{stem}0", f"dri{stem}1", f"dri{stem}2"]
        g0, gc, gs = inverse_inductance_parts(self.generator)
        resistance = [self.rs] * 3 + [self.rr] * 3
        a_entries = {}
        for k in range(6):
            for j in range(6):
                terms = ([literal(resistance[k] * g0[k, j])] if g0[k, j] != 0.0 else []) \
                    + ([f"ce * {literal(resistance[k] * gc[k, j])}"] if gc[k, j] != 0.0 else []) \
                    + ([f"se * {literal(resistance[k] * gs[k, j])}"] if gs[k, j] != 0.0 else [])
                if terms:
                    a_entries[(k, j)] = "(" + " + ".join(terms) + ")"
        return "dt_dth", dt_dpsi, d_ri, a_entries


def compiled_machine_series(generator: GeneratorParameters, psi, rotor_angle):
    """(T_em [N·m], i [A] of shape (samples, 6)) over every sample from the fluxes ``psi`` [Wb] (samples × 6,
    any strides, e.g. the flux sensor's columns) and the rotor's mechanical angle [rad] (θ = P · angle), by
    :meth:`MachineSource.history_source` compiled to C (:mod:`mbs_models.kernel_native`): equal to
    :func:`electrical.machine.electromagnetic_torque_from_flux` and :func:`electrical.machine.currents` to
    rounding. None when that path is off or unavailable (the caller takes those functions)."""
    import numpy as np

    from mbs_models import kernel_native
    psi = np.asarray(psi, dtype=float)
    angle = np.asarray(rotor_angle, dtype=float)
    if psi.ndim != 2 or psi.shape[1] != 6 or angle.shape != (psi.shape[0],):
        return None
    rows = kernel_native.history_rows(MachineSource(generator).history_source(), (1, 6), 2, 1)
    if rows is None:
        return None
    out = np.empty((7, psi.shape[0], 1))
    kernel_native.run_rows(rows, np.zeros(psi.shape[0]), angle[:, None], psi, (0.0, 0.0), out)
    return out[0, :, 0], out[1:, :, 0].T
