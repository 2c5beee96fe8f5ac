"""SAE J211-1 / ISO 6487 channel-frequency-class (CFC) filter.

The filter is the J211-1 Appendix C 2-pole Butterworth section, run forward and then backward
over the record: zero phase, 4 poles, squared magnitude. The coefficients are computed here from
the published formulas; the difference equation runs in a small numba loop.

References
----------
SAE J211-1 (1995), *Instrumentation for Impact Test, Part 1: Electronic Instrumentation*,
Appendix C. ISO 6487 (2015), *Road vehicles -- Measurement techniques in impact tests --
Instrumentation*, Annex A.
"""

import math
import warnings
from enum import Enum

import numba
import numpy as np

__all__ = ["FilterStandard", "cfc_coefficients", "cfc_filter"]

#: Nominal -3 dB frequency F_H (Hz) of each channel frequency class (J211-1).
NOMINAL_CUTOFF_HZ = {60: 100.0, 180: 300.0, 600: 1000.0, 1000: 1650.0}

#: Recommended minimum ratio of sample rate to F_H (common practice: fs >= 10 F_H).
RECOMMENDED_RATE_RATIO = 10.0

#: Pad length in periods of F_H; the filter's start-up transient decays by about e^-22 in it.
PAD_PERIODS = 4.0
MIN_PAD_SAMPLES = 100


class FilterStandard(Enum):
    """Which document's design frequency omega_d the CFC filter uses.

    ``SAE_J211_1995``: omega_d = 2 pi CFC 2.0775 (J211-1 Appendix C).
    ``ISO_6487``: omega_d = 2 pi CFC 1.25 / 0.6 (ISO 6487 Annex A), about 0.28 % higher.
    """

    SAE_J211_1995 = "SAE_J211_1995"
    ISO_6487 = "ISO_6487"

    @property
    def design_factor(self) -> float:
        """Ratio omega_d / (2 pi CFC), dimensionless."""
        return 2.0775 if self is FilterStandard.SAE_J211_1995 else 1.25 / 0.6


def _validated_design(cfc, sample_rate_hz, standard, stacklevel):
    """Check the arguments at the boundary; return (cfc, fs, standard) in canonical types."""
    try:
        known_class = not isinstance(cfc, bool) and cfc in NOMINAL_CUTOFF_HZ
    except TypeError:  # unhashable, e.g. an array
        known_class = False
    if not known_class:
        raise ValueError(
            f"cfc must be one of the channel frequency classes "
            f"{sorted(NOMINAL_CUTOFF_HZ)}, got {cfc!r} (pass the class number, not the "
            f"-3 dB frequency)"
        )
    cfc = int(cfc)
    try:
        standard = FilterStandard(standard)
    except ValueError:
        raise ValueError(
            f"standard must be a FilterStandard or one of "
            f"{[s.value for s in FilterStandard]}, got {standard!r}"
        ) from None
    try:
        fs = float(sample_rate_hz)
    except (TypeError, ValueError):
        fs = math.nan
    if not (math.isfinite(fs) and fs > 0.0):
        raise ValueError(f"sample_rate_hz must be finite and > 0, got {sample_rate_hz!r}")
    cutoff = NOMINAL_CUTOFF_HZ[cfc]
    design_hz = cfc * standard.design_factor
    # tan(omega_d T / 2) is infinite or negative once omega_d reaches the Nyquist frequency.
    if fs / 2.0 <= design_hz:
        raise ValueError(
            f"sample_rate_hz = {fs:g} Hz is too low for CFC {cfc}: its Nyquist frequency "
            f"{fs / 2.0:g} Hz must exceed the design frequency omega_d/(2 pi) = "
            f"{design_hz:g} Hz (the class's -3 dB frequency is about {cutoff:g} Hz)"
        )
    if fs < RECOMMENDED_RATE_RATIO * cutoff:
        warnings.warn(
            f"sample_rate_hz = {fs:g} Hz is below the recommended "
            f"{RECOMMENDED_RATE_RATIO:g} x {cutoff:g} Hz for CFC {cfc}; the filter's gain "
            f"deviates from the analog class near the cut-off",
            UserWarning,
            stacklevel=stacklevel,
        )
    return cfc, fs, standard


def _coefficients(cfc, fs, standard):
    """J211-1 Appendix C formulas, for arguments already validated."""
    omega_d = 2.0 * math.pi * cfc * standard.design_factor
    half_angle = omega_d / fs / 2.0
    omega_a = math.sin(half_angle) / math.cos(half_angle)  # as the standard writes tan
    denominator = 1.0 + math.sqrt(2.0) * omega_a + omega_a**2
    a0 = omega_a**2 / denominator
    b1 = -2.0 * (omega_a**2 - 1.0) / denominator
    b2 = (-1.0 + math.sqrt(2.0) * omega_a - omega_a**2) / denominator
    return a0, 2.0 * a0, a0, b1, b2


def cfc_coefficients(cfc, sample_rate_hz, standard=FilterStandard.SAE_J211_1995):
    """Coefficients of the J211-1 Appendix C 2-pole Butterworth section.

    The section is the difference equation
    ``Y[t] = a0 X[t] + a1 X[t-1] + a2 X[t-2] + b1 Y[t-1] + b2 Y[t-2]``
    with omega_a = tan(omega_d T / 2), a0 = omega_a^2 / D, a1 = 2 a0, a2 = a0,
    b1 = -2 (omega_a^2 - 1) / D, b2 = (-1 + sqrt(2) omega_a - omega_a^2) / D and
    D = 1 + sqrt(2) omega_a + omega_a^2. Its gain at zero frequency is exactly 1.

    Parameters
    ----------
    cfc : int
        Channel frequency class: 60, 180, 600 or 1000 (not the -3 dB frequency).
    sample_rate_hz : float
        Sample rate 1/T of the uniformly sampled channel, Hz. Must be finite, > 0 and give a
        Nyquist frequency above omega_d / (2 pi); below 10 x the class's -3 dB frequency a
        ``UserWarning`` is issued.
    standard : FilterStandard or str, optional
        Design frequency: ``SAE_J211_1995`` (omega_d = 2 pi CFC 2.0775, default) or
        ``ISO_6487`` (omega_d = 2 pi CFC 1.25/0.6).

    Returns
    -------
    tuple of float
        ``(a0, a1, a2, b1, b2)``, dimensionless, in the sign convention of the equation above
        (feedback terms added, not subtracted).

    Raises
    ------
    ValueError
        If ``cfc`` is not a class, ``standard`` is unknown or ``sample_rate_hz`` is invalid or
        too low.
    """
    return _coefficients(*_validated_design(cfc, sample_rate_hz, standard, stacklevel=3))


@numba.njit(cache=True)
def _second_order_pass(x, y, a0, a1, a2, b1, b2):
    """One pass of the difference equation over x into y, started in steady state at x[0]."""
    # Past inputs and outputs equal x[0]: a constant record passes through unchanged.
    x1 = x[0]
    x2 = x[0]
    y1 = x[0]
    y2 = x[0]
    for i in range(x.shape[0]):
        xi = x[i]
        yi = a0 * xi + a1 * x1 + a2 * x2 + b1 * y1 + b2 * y2
        y[i] = yi
        x2 = x1
        x1 = xi
        y2 = y1
        y1 = yi


def _pad_length(cfc, fs, n_samples):
    """Samples of point-reflected padding at each end, at most n_samples - 1."""
    wanted = max(MIN_PAD_SAMPLES, math.ceil(PAD_PERIODS * fs / NOMINAL_CUTOFF_HZ[cfc]))
    return min(wanted, n_samples - 1), wanted


def cfc_filter(x, sample_rate_hz, cfc, standard=FilterStandard.SAE_J211_1995):
    """Filter a uniformly sampled channel with the phaseless 4-pole CFC filter.

    Forward-then-backward pass of the J211-1 Appendix C section over point-reflected padding
    (see Notes): zero phase, squared magnitude; constants and straight lines pass unchanged.

    Parameters
    ----------
    x : array_like of float, shape (n,)
        Channel values at uniform sample interval, any unit (the output has the same unit).
    sample_rate_hz : float
        Sample rate, Hz (see :func:`cfc_coefficients` for the limits).
    cfc : int
        Channel frequency class: 60, 180, 600 or 1000.
    standard : FilterStandard or str, optional
        ``SAE_J211_1995`` (default) or ``ISO_6487``.

    Returns
    -------
    numpy.ndarray of float64, shape (n,)
        The filtered channel, same unit and sign as ``x``; zero time shift.

    Raises
    ------
    ValueError
        If ``x`` is not 1-D with at least 2 finite samples, or for the reasons listed in
        :func:`cfc_coefficients`.

    Notes
    -----
    Method:

    1. Pad each end by point reflection about the end sample,
       ``x_pad = 2 x_end - x_mirror``, with ``max(100, ceil(4 fs / F_H))`` samples (four
       periods of the class's -3 dB frequency F_H; capped at ``len(x) - 1`` with a warning for
       shorter records). A straight line continues as the same line.
    2. Run the J211-1 Appendix C section (:func:`cfc_coefficients`) forward over the padded
       record, starting in steady state at its first sample (all past inputs and outputs equal
       to it), so a constant produces no start-up transient.
    3. Run the same section backward over the result, started in steady state at its last
       sample, and drop the padding.

    The start-up transients of the two passes decay inside the padding (the section's time
    constant is about 0.11/CFC s, the pad about 2.4/CFC s). Unlike pyisomme this seeds each
    pass with the padded end sample instead of the mean of the first ten samples; unlike
    ``scipy.signal.filtfilt`` the pad length is tied to the class, not to the coefficients.
    """
    cfc, fs, standard = _validated_design(cfc, sample_rate_hz, standard, stacklevel=3)
    values = np.asarray(x, dtype=np.float64)
    if values.ndim != 1 or values.shape[0] < 2:
        raise ValueError(f"x must be 1-D with at least 2 samples, got shape {values.shape}")
    if not np.all(np.isfinite(values)):
        raise ValueError("x contains NaN or infinite samples; the filter would spread them")
    n_pad, wanted = _pad_length(cfc, fs, values.shape[0])
    if n_pad < wanted:
        warnings.warn(
            f"record of {values.shape[0]} samples is shorter than the {wanted}-sample padding "
            f"for CFC {cfc} at {fs:g} Hz; end effects are not fully removed",
            UserWarning,
            stacklevel=2,
        )
    head = 2.0 * values[0] - values[n_pad:0:-1]
    tail = 2.0 * values[-1] - values[-2 : -n_pad - 2 : -1]
    padded = np.concatenate((head, values, tail))
    a0, a1, a2, b1, b2 = _coefficients(cfc, fs, standard)
    forward = np.empty_like(padded)
    _second_order_pass(padded, forward, a0, a1, a2, b1, b2)
    backward = np.empty_like(padded)
    _second_order_pass(forward[::-1].copy(), backward, a0, a1, a2, b1, b2)
    return backward[::-1][n_pad : n_pad + values.shape[0]].copy()
