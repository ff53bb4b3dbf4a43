"""Pure analysis functions: signals with known answers in, numbers with units out."""

from rtahs.analysis.aero import VACurve, force_coefficients, scruton_number, va_curve
from rtahs.analysis.damping import DecayFit, equivalent_damping_ratio, log_decrement, peak_frequency_hz
from rtahs.analysis.frf import DelayFit, FrequencyResponse, delay_from_phase, frequency_response
from rtahs.analysis.nrms import nrms_pct, pure_delay_nrms
from rtahs.analysis.sine_fit import SineFit, delay_and_ratio, fit_sine

__all__ = [
    "DecayFit",
    "DelayFit",
    "FrequencyResponse",
    "SineFit",
    "VACurve",
    "delay_and_ratio",
    "delay_from_phase",
    "equivalent_damping_ratio",
    "fit_sine",
    "force_coefficients",
    "frequency_response",
    "log_decrement",
    "nrms_pct",
    "peak_frequency_hz",
    "pure_delay_nrms",
    "scruton_number",
    "va_curve",
]
