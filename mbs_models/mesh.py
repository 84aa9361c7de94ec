"""Mesh laws of a planetary stage (plain numpy, no Exudyn): damping, stiffness, transmission error.

Equation numbers are the paper's (Daneshi-Far et al., ICEM 2012); SPEC.md section 3.
"""
from __future__ import annotations

import math

import numpy as np

from .validation import ParameterError, require_choice, require_positive, require_positive_int


def mesh_damping_sun_planet(damping_ratio: float, mean_stiffness: float, inertia_sun: float,
                            inertia_planet: float, base_radius_sun: float, base_radius_planet: float) -> float:
    """Sun–planet mesh damping [N·s/m], eq. (18) with the mean stiffness:

    d_sp = 2 ζ sqrt( k̄ J_s J_p / (rb_s² J_p + rb_p² J_s) ),

    J_s being the sun's whole rotational inertia in the model (generator rotor included).
    """
    reduced = inertia_sun * inertia_planet / (base_radius_sun ** 2 * inertia_planet
                                              + base_radius_planet ** 2 * inertia_sun)
    return 2.0 * damping_ratio * math.sqrt(mean_stiffness * reduced)


def mesh_damping_ring_planet(damping_ratio: float, mean_stiffness: float, inertia_planet: float,
                             base_radius_planet: float) -> float:
    """Ring–planet mesh damping [N·s/m], eq. (19) with the mean stiffness: d_rp = 2 ζ sqrt(k̄ J_p / rb_p²)."""
    return 2.0 * damping_ratio * math.sqrt(mean_stiffness * inertia_planet / base_radius_planet ** 2)


# ---------------------------------------------------------------------------
# Mesh stiffness as a function of the mesh angle (eqs. (20)-(23), SPEC.md section 3)
#
# φ is the mesh phase in cycles (φ_sp = Z_s(θ_s − θ_c)/2π, φ_rp = Z_r(θ_c − θ_r)/2π), γ a phase offset in
# cycles. Over one cycle the stiffness is 2 K_min while 0 <= frac(φ − γ) < ε − 1 (two pairs in contact) and
# K_min elsewhere, so the mean is ε K_min. The numpy functions below take arrays (tests, post-processing);
# :func:`scalar_stiffness_function` builds the same laws as float-only closures for the solver's user
# functions, where numpy's per-call overhead would dominate.
# ---------------------------------------------------------------------------


WAVEFORMS = ("rectangular", "fourier", "smoothed", "constant")
PHASINGS = ("in_phase", "geometric")
CONTACT_LAWS = ("linear", "contact_loss")
TE_FORMS = ("paper", "kinematic")


def _check_contact_ratio(contact_ratio: float) -> float:
    eps = float(contact_ratio)
    if not 1.0 <= eps <= 2.0:
        raise ParameterError("contact_ratio", contact_ratio, "must be in [1, 2] for the K_min/2 K_min mesh law")
    return eps


def stiffness_rectangular(phi, k_min: float, contact_ratio: float, phase: float = 0.0):
    """Rectangular mesh stiffness [N/m]: 2 K_min while frac(φ − γ) < ε − 1, K_min elsewhere (SPEC.md 3).

    phi : mesh phase [cycles] (scalar or array);  phase : γ [cycles]
    """
    eps = _check_contact_ratio(contact_ratio)
    x = np.mod(np.asarray(phi, dtype=float) - phase, 1.0)
    return np.where(x < eps - 1.0, 2.0 * k_min, k_min)


def fourier_coefficients(k_min: float, contact_ratio: float, harmonics: int) -> tuple[float, np.ndarray]:
    """Mean and cosine amplitudes of the rectangular wave's Fourier series, eq. (20).

    k(φ) = k̄ + Σ_{n=1..H} A_n cos(2π n (φ − γ − (ε − 1)/2)),  k̄ = ε K_min,
    A_n = 2 K_min sin(n π (ε − 1)) / (n π)   [N/m].
    (The series is centred on the middle of the double-contact interval, which makes it a cosine series.)
    """
    eps = _check_contact_ratio(contact_ratio)
    require_positive_int("harmonics", harmonics)
    n = np.arange(1, harmonics + 1)
    return eps * k_min, 2.0 * k_min * np.sin(n * math.pi * (eps - 1.0)) / (n * math.pi)


def stiffness_fourier(phi, k_min: float, contact_ratio: float, harmonics: int, phase: float = 0.0):
    """Mesh stiffness [N/m] as the rectangular wave's Fourier series (20) truncated to ``harmonics`` terms."""
    mean, amps = fourier_coefficients(k_min, contact_ratio, harmonics)
    arg = 2.0 * math.pi * (np.asarray(phi, dtype=float) - phase - 0.5 * (contact_ratio - 1.0))
    n = np.arange(1, harmonics + 1)
    return mean + np.tensordot(np.cos(np.multiply.outer(arg, n)), amps, axes=([-1], [0]))


def stiffness_fourier_derivative(phi, k_min: float, contact_ratio: float, harmonics: int, phase: float = 0.0):
    """dk/dφ [N/m per mesh cycle] of the truncated Fourier series (20): the parametric power ½ (dk/dφ) φ̇ δ²
    that a time-varying mesh stiffness feeds into the system (used by energy balances)."""
    _, amps = fourier_coefficients(k_min, contact_ratio, harmonics)
    arg = 2.0 * math.pi * (np.asarray(phi, dtype=float) - phase - 0.5 * (contact_ratio - 1.0))
    n = np.arange(1, harmonics + 1)
    return -2.0 * math.pi * np.tensordot(np.sin(np.multiply.outer(arg, n)), amps * n, axes=([-1], [0]))


def _smooth_step_cdf(s, width):
    """CDF of a Hann kernel of total width ``width`` [cycles], for |s| <= width/2 (C¹-smooth step)."""
    return 0.5 + s / width + np.sin(2.0 * math.pi * s / width) / (2.0 * math.pi)


def _periodic_step(y, width):
    # Σ_k C(y − k) up to a constant: the number of edges passed plus the ramp of the nearest one.
    k0 = np.floor(y + 0.5)
    s = np.clip(y - k0, -0.5 * width, 0.5 * width)
    return k0 + _smooth_step_cdf(s, width)


def stiffness_smoothed(phi, k_min: float, contact_ratio: float, smoothing: float, phase: float = 0.0):
    """Smoothed rectangular stiffness [N/m]: the rectangle convolved with a Hann kernel of width ``smoothing``
    [cycles] (< 0.5). The mean stays ε K_min exactly; when the double-contact part (ε − 1) is shorter than the
    kernel the peak stays below 2 K_min."""
    eps = _check_contact_ratio(contact_ratio)
    w = require_positive("smoothing", smoothing)
    if w >= 0.5:
        raise ParameterError("smoothing", smoothing, "must be < 0.5 mesh cycles")
    x = np.asarray(phi, dtype=float) - phase
    return k_min + k_min * (_periodic_step(x, w) - _periodic_step(x - (eps - 1.0), w))


def stiffness_constant(phi, k_min: float, contact_ratio: float, phase: float = 0.0):
    """Constant mesh stiffness ε K_min [N/m] (the paper's Fig. 7c comparison case)."""
    eps = _check_contact_ratio(contact_ratio)
    return np.full(np.shape(phi), eps * k_min)


def mesh_stiffness(phi, waveform: str, k_min: float, contact_ratio: float, phase: float = 0.0,
                   harmonics: int = 10, smoothing: float = 0.05):
    """Mesh stiffness [N/m] of the named waveform ('rectangular', 'fourier', 'smoothed', 'constant')."""
    require_choice("mesh.waveform", waveform, WAVEFORMS)
    if waveform == "rectangular":
        return stiffness_rectangular(phi, k_min, contact_ratio, phase)
    if waveform == "fourier":
        return stiffness_fourier(phi, k_min, contact_ratio, harmonics, phase)
    if waveform == "smoothed":
        return stiffness_smoothed(phi, k_min, contact_ratio, smoothing, phase)
    return stiffness_constant(phi, k_min, contact_ratio, phase)


def scalar_stiffness_function(waveform: str, k_min: float, contact_ratio: float, harmonics: int = 10,
                              smoothing: float = 0.05):
    """Float-only closure k(x) [N/m] of the named waveform, with x = φ − γ [cycles].

    Same law as :func:`mesh_stiffness`, written for the solver's user functions: plain ``math`` on floats,
    constants bound at build time, and the Fourier series (20) from one cos and one sin and the angle-addition
    recurrence instead of H calls to cos.
    """
    require_choice("mesh.waveform", waveform, WAVEFORMS)
    eps = _check_contact_ratio(contact_ratio)
    d = eps - 1.0
    k_min = float(k_min)
    two_k = 2.0 * k_min
    floor, cos, sin, two_pi = math.floor, math.cos, math.sin, 2.0 * math.pi
    if waveform == "constant":
        k_mean = eps * k_min

        def k_constant(x: float) -> float:
            return k_mean
        return k_constant
    if waveform == "rectangular":
        def k_rect(x: float) -> float:
            return two_k if x - floor(x) < d else k_min
        return k_rect
    if waveform == "smoothed":
        w = float(smoothing)
        half = 0.5 * w
        inv_w = 1.0 / w
        c2 = two_pi * inv_w
        inv_2pi = 1.0 / two_pi

        def step(y: float) -> float:
            k0 = floor(y + 0.5)
            s = y - k0
            if s >= half:
                return k0 + 1.0
            if s <= -half:
                return k0
            return k0 + 0.5 + s * inv_w + sin(c2 * s) * inv_2pi

        def k_smooth(x: float) -> float:
            return k_min + k_min * (step(x) - step(x - d))
        return k_smooth
    mean, amps = fourier_coefficients(k_min, eps, harmonics)
    amps = tuple(float(a) for a in amps)
    shift = 0.5 * d

    def k_fourier(x: float) -> float:
        a = two_pi * (x - shift)
        c1 = cos(a)
        s1 = sin(a)
        c, s = c1, s1
        total = mean
        for amp in amps:
            total += amp * c
            c, s = c * c1 - s * s1, s * c1 + c * s1
        return total
    return k_fourier


def mesh_phases(phasing: str, teeth_sun: int, teeth_ring: int, planet_angles, sun_ring_phase: float = 0.0
                ) -> tuple[np.ndarray, np.ndarray]:
    """Phase offsets γ [cycles, in [0, 1)] of the sun–planet and ring–planet meshes of each planet.

    'in_phase': all zero (the paper). 'geometric' (Parker and Lin, J. Mech. Des. 2004): planet n at ψ_n meets
    the sun's teeth Z_s ψ_n/2π cycles later than planet 0 and the ring's Z_r ψ_n/2π cycles earlier (the sun
    turns forward relative to the carrier, the ring backward), so γ_sn = frac(Z_s ψ_n/2π) and
    γ_rn = frac(γ_rs − Z_r ψ_n/2π). The sun-to-ring phase γ_rs of one planet depends on tooth thickness, which
    the parameters do not hold; it is given (``sun_ring_phase``, default 0).
    """
    require_choice("mesh.phasing", phasing, PHASINGS)
    psi = np.asarray(planet_angles, dtype=float)
    if phasing == "in_phase":
        return np.zeros(psi.size), np.zeros(psi.size)
    gamma_s = np.mod(teeth_sun * psi / (2.0 * math.pi), 1.0)
    gamma_r = np.mod(sun_ring_phase - teeth_ring * psi / (2.0 * math.pi), 1.0)
    # 1 − 1e-16 rounding would look like a full cycle; snap those to 0
    gamma_s[np.isclose(gamma_s, 1.0, atol=1e-12)] = 0.0
    gamma_r[np.isclose(gamma_r, 1.0, atol=1e-12)] = 0.0
    return gamma_s, gamma_r


def transmission_errors(form: str, amplitudes: tuple[float, float, float], phases: tuple[float, float, float],
                        theta_sun, theta_carrier, theta_planet, psi: float, theta_ring=0.0,
                        omega_sun=0.0, omega_carrier=0.0, omega_planet=0.0, omega_ring=0.0,
                        cos=np.cos, sin=np.sin):
    """Transmission errors e_sp, e_rp [m] of one planet, eq. (17), and their rates [m/s].

    amplitudes = (e_b,sun, e_b,planet, e_b,ring) [m];  phases = (φ_sun, φ_planet, φ_ring) [rad]
    'paper':     e_jp = e_b,p cos(θ_p − φ_p) + e_b,j cos(θ_j − φ_j)   (absolute angles, θ_ring = ring angle)
    'kinematic': e_jp = e_b,p cos(θ_p − θ_c − φ_p) + e_b,j cos(θ_j − θ_c − ψ − φ_j)
                 (each gear's angle relative to the carrier and to the planet's position ψ)
    Works on floats (pass cos=math.cos, sin=math.sin) or arrays. Returns (e_sp, e_rp, ė_sp, ė_rp).
    """
    e_s, e_p, e_r = amplitudes
    f_s, f_p, f_r = phases
    if form == "paper":
        a_p, w_p = theta_planet - f_p, omega_planet
        a_s, w_s = theta_sun - f_s, omega_sun
        a_r, w_r = theta_ring - f_r, omega_ring
    elif form == "kinematic":
        a_p, w_p = theta_planet - theta_carrier - f_p, omega_planet - omega_carrier
        a_s, w_s = theta_sun - theta_carrier - psi - f_s, omega_sun - omega_carrier
        a_r, w_r = theta_ring - theta_carrier - psi - f_r, omega_ring - omega_carrier
    else:
        raise ParameterError("transmission_error.form", form, "must be one of " + ", ".join(map(repr, TE_FORMS)))
    planet = e_p * cos(a_p)
    planet_rate = -e_p * sin(a_p) * w_p
    e_sp = planet + e_s * cos(a_s)
    e_rp = planet + e_r * cos(a_r)
    return e_sp, e_rp, planet_rate - e_s * sin(a_s) * w_s, planet_rate - e_r * sin(a_r) * w_r


def mesh_force(stiffness, deflection, deflection_rate, damping: float, contact_law: str = "linear"):
    """Mesh force F = k δ + d δ̇ [N] along the line of action (SPEC.md section 3).

    'linear': the paper's law, F may change sign; 'contact_loss': F = 0 while δ < 0 (teeth apart), and
    F = max(k δ + d δ̇, 0) otherwise (the damping of separating teeth cannot make them pull).
    """
    require_choice("mesh.contact_law", contact_law, CONTACT_LAWS)
    force = stiffness * deflection + damping * deflection_rate
    if contact_law == "contact_loss":
        force = np.where(np.asarray(deflection) < 0.0, 0.0, np.maximum(force, 0.0))
    return force
