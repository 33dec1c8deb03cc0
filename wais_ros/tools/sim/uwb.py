"""A DW1000-like UWB radio: paths through the floor plan, the CIR accumulator, the chip's
leading-edge timestamp and double-sided two-way ranging with drifting clocks.

Paths come from the same image-source method and walls as Wi-Fi (``channel.propagation_paths``):
the direct path and the wall reflections, each with its length, the losses of the walls it
crosses and of the wall it reflects off (UWB's own material losses) and the excess delay of the
walls it passes through (a wall of permittivity eps and thickness d delays by
``(sqrt(eps) - 1) d``). The CIR is what the chip's accumulator holds: per path a
raised-cosine pulse (the IEEE 802.15.4a reference pulse of the 499.2 MHz channels: 2 ns,
roll-off 0.6) at the path's delay with the carrier phase of its length, sampled at
2 x 499.2 MHz into 1016 taps, the strongest path aligned near tap 745 with a random sub-tap
phase, plus complex Gaussian noise at the receiver's noise floor raised by the preamble
accumulation gain. The chip timestamps a frame at its leading edge: the first tap, searching
back from the peak, above a threshold (a multiple of the noise or a fraction of the peak,
whichever is higher), interpolated between taps and quantised to 1/64 tap; the antenna delay is
calibrated on a strong LOS pulse. So its biases are the real ones: late at low SNR, a missed
(too weak) direct path in NLOS, the walls' excess delay, the sub-tap interpolation pattern.
"""

from dataclasses import dataclass

import numpy as np

from wais_ros.core.subcarriers import SPEED_OF_LIGHT
from wais_ros.tools.sim.channel import path_loss_db, propagation_paths
from wais_ros.tools.sim.floorplan import FloorPlan

#: DW1000 CIR sample period: half a period of the 499.2 MHz chip clock (~1.0016 ns)
SAMPLE_PERIOD_S = 1.0 / (2.0 * 499.2e6)
#: DW1000 accumulator length at PRF 64 MHz
ACCUMULATOR_TAPS = 1016
#: DW1000 timestamp unit: 1 / (128 x 499.2 MHz) ~ 15.65 ps
TIMESTAMP_UNIT_S = 1.0 / (128.0 * 499.2e6)
#: the chip reports its first-path index in 1/64 tap
_FP_STEP = 1.0 / 64.0
#: half-width (taps) of the window in which a path's pulse is added to the accumulator
_PULSE_HALF_TAPS = 24


@dataclass(frozen=True)
class UwbRadioSpec:
    """The DW1000-like transceivers (the same on anchors and tags)."""

    centre_hz: float = 6489.6e6  # channel 5
    tx_power_dbm: float = -14.3  # -41.3 dBm/MHz over 499.2 MHz
    noise_figure_db: float = 6.0
    accumulation_gain_db: float = 30.1  # 1024 preamble symbols accumulated
    noise_counts: float = 40.0  # accumulator noise RMS per tap (chip units)
    pulse_width_ns: float = 2.0
    pulse_rolloff: float = 0.6
    peak_tap: float = 745.0  # where the accumulator window puts the strongest path
    lde_noise_multiple: float = 6.0  # leading-edge threshold: noise RMS multiple ...
    lde_peak_fraction: float = 0.25  # ... or fraction of the peak, whichever is higher
    lde_search_taps: int = 60  # taps searched back from the peak
    reply_delay_s: float = 300e-6  # DS-TWR reply delay on both sides
    clock_ppm: float = 10.0  # crystal offset of each device, 1-sigma
    clock_walk_ppm: float = 0.05  # its random walk per sqrt(second)
    path_loss_exponent: float = 2.0
    reflection_order: int = 1


@dataclass
class UwbPaths:
    """Paths from one anchor to a batch of tag positions (``frame`` ascending)."""

    frame: np.ndarray  # (V,) which tag position
    length_m: np.ndarray  # (V,) geometric length plus the walls' excess delay, metres
    gain_db: np.ndarray  # (V,) received power, dBm
    sign: np.ndarray  # (V,) +1, or -1 per reflection (phase flip)
    wall: np.ndarray  # (V,) wall reflected off, -1 for the direct path
    nlos: np.ndarray  # (F,) walls block the direct path


def _plan_with(plan: FloorPlan, penetration: np.ndarray, reflection: np.ndarray) -> FloorPlan:
    return FloorPlan(plan.start, plan.end, penetration, reflection)


def uwb_paths(
    anchor: np.ndarray,
    tags: np.ndarray,
    plan: FloorPlan,
    excess_delay_m: np.ndarray,
    radio: UwbRadioSpec,
) -> UwbPaths:
    """Direct and reflected paths from ``anchor`` (3,) to each tag position ``tags`` (F, 3).

    ``plan`` carries UWB's losses; ``excess_delay_m`` (W,) is each wall's excess delay.
    """
    tags = np.asarray(tags, dtype=np.float64).reshape(-1, 3)
    order = radio.reflection_order
    paths = propagation_paths(anchor, tags[:, :2], plan, order)
    delay_plan = _plan_with(plan, excess_delay_m, np.zeros(plan.n_walls))
    extra = propagation_paths(anchor, tags[:, :2], delay_plan, order).loss_db
    geometric = np.linalg.norm(paths.source - tags[paths.frame], axis=1)
    gain = radio.tx_power_dbm - path_loss_db(geometric, radio.centre_hz, radio.path_loss_exponent)
    return UwbPaths(
        frame=paths.frame,
        length_m=geometric + extra,
        gain_db=gain - paths.loss_db,
        sign=np.where(paths.reflections % 2, -1.0, 1.0),
        wall=paths.wall,
        nlos=paths.nlos,
    )


def noise_floor_dbm(radio: UwbRadioSpec) -> float:
    """Thermal noise over the 499.2 MHz channel plus the receiver's noise figure, dBm."""
    return float(-174.0 + 10.0 * np.log10(499.2e6) + radio.noise_figure_db)


def path_snr_db(gain_dbm: np.ndarray, radio: UwbRadioSpec) -> np.ndarray:
    """Per-tap SNR of a path's pulse peak in the accumulator (after preamble accumulation)."""
    return np.asarray(gain_dbm) + radio.accumulation_gain_db - noise_floor_dbm(radio)


def pulse(t_taps: np.ndarray, radio: UwbRadioSpec) -> np.ndarray:
    """The raised-cosine pulse (peak 1) at ``t_taps`` taps from its centre."""
    t = np.asarray(t_taps, dtype=np.float64) * SAMPLE_PERIOD_S / (radio.pulse_width_ns * 1e-9)
    beta = radio.pulse_rolloff
    denom = 1.0 - (2.0 * beta * t) ** 2
    singular = np.abs(denom) < 1e-10
    with np.errstate(divide="ignore", invalid="ignore"):
        value = np.sinc(t) * np.cos(np.pi * beta * t) / denom
    return np.where(singular, np.pi / 4.0 * np.sinc(1.0 / (2.0 * beta)), value)


@dataclass
class Accumulator:
    """CIRs of a batch of receptions and where their paths truly arrived."""

    cir: np.ndarray  # (F, 1016) complex, chip units
    first_arrival_tap: np.ndarray  # (F,) the true arrival of the shortest path, taps
    #: per path of the UwbPaths: arrival tap (NaN outside the accumulator)
    arrival_tap: np.ndarray


def accumulate(
    paths: UwbPaths, n_frames: int, radio: UwbRadioSpec, rng: np.random.Generator
) -> Accumulator:
    """The accumulator of each reception: pulses of every path plus noise."""
    n = ACCUMULATOR_TAPS
    amplitude = radio.noise_counts * 10.0 ** (path_snr_db(paths.gain_db, radio) / 20.0)
    # the window: the strongest path of each frame at peak_tap + a random sub-tap phase
    strongest = np.full(n_frames, -np.inf)
    np.maximum.at(strongest, paths.frame, paths.gain_db)
    is_strongest = paths.gain_db >= strongest[paths.frame]
    ref_length = np.full(n_frames, np.inf)
    np.minimum.at(ref_length, paths.frame[is_strongest], paths.length_m[is_strongest])
    shortest = np.full(n_frames, np.inf)
    np.minimum.at(shortest, paths.frame, paths.length_m)
    tap_m = SAMPLE_PERIOD_S * SPEED_OF_LIGHT
    offset = radio.peak_tap + rng.uniform(0.0, 1.0, n_frames) - ref_length / tap_m
    arrival = paths.length_m / tap_m + offset[paths.frame]
    phase = -2.0 * np.pi * radio.centre_hz * paths.length_m / SPEED_OF_LIGHT
    inside = (arrival >= 0.0) & (arrival < n)
    cir = (rng.standard_normal((n_frames, n)) + 1j * rng.standard_normal((n_frames, n))) * (
        radio.noise_counts / np.sqrt(2.0)
    )
    base = np.floor(arrival[inside]).astype(np.int64)
    window = np.arange(-_PULSE_HALF_TAPS, _PULSE_HALF_TAPS + 1)
    taps = base[:, None] + window[None, :]
    shape = pulse(taps - arrival[inside][:, None], radio)
    coeff = (amplitude * paths.sign * np.exp(1j * phase))[inside]
    valid = (taps >= 0) & (taps < n)
    rows = np.broadcast_to(paths.frame[inside][:, None], taps.shape)
    np.add.at(cir, (rows[valid], taps[valid]), (coeff[:, None] * shape)[valid])
    return Accumulator(
        cir=cir,
        first_arrival_tap=shortest / tap_m + offset,
        arrival_tap=np.where(inside, arrival, np.nan),
    )


def _crossing(magnitude: np.ndarray, threshold: np.ndarray, radio: UwbRadioSpec) -> np.ndarray:
    """Fractional index where each row first rises through its threshold before its peak;
    NaN where no tap reaches it (the chip detects no first path: the frame is lost)."""
    n_frames, n = magnitude.shape
    peak = np.argmax(magnitude, axis=1)
    idx = np.arange(n)[None, :]
    window = (idx >= (peak - radio.lde_search_taps)[:, None]) & (idx <= peak[:, None])
    above = (magnitude >= threshold[:, None]) & window
    k = np.argmax(above, axis=1)  # the earliest tap above threshold in the window
    rows = np.arange(n_frames)
    prev = np.maximum(k - 1, 0)
    lo, hi = magnitude[rows, prev], magnitude[rows, k]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(hi > lo, (threshold - lo) / (hi - lo), 1.0)
    return np.where(above.any(axis=1), prev + np.clip(frac, 0.0, 1.0), np.nan)


def leading_edge(cir: np.ndarray, radio: UwbRadioSpec) -> np.ndarray:
    """The chip's first-path index of each CIR row (taps, in 1/64 steps)."""
    magnitude = np.abs(cir)
    noise_end = max(int(radio.peak_tap) - 2 * radio.lde_search_taps, 16)
    noise = np.sqrt(np.mean(magnitude[:, :noise_end] ** 2, axis=1))
    threshold = np.maximum(
        radio.lde_noise_multiple * noise, radio.lde_peak_fraction * magnitude.max(axis=1)
    )
    return np.round(_crossing(magnitude, threshold, radio) / _FP_STEP) * _FP_STEP


def antenna_delay_taps(radio: UwbRadioSpec) -> float:
    """Where the leading edge of a strong noiseless pulse lies from its centre, averaged over
    the sub-tap phase: the offset the antenna-delay calibration removes (negative)."""
    phases = (np.arange(64) + 0.5) / 64.0
    taps = np.arange(ACCUMULATOR_TAPS)[None, :]
    centre = radio.peak_tap + phases[:, None]
    magnitude = np.abs(pulse(taps - centre, radio))
    threshold = radio.lde_peak_fraction * magnitude.max(axis=1)
    return float(np.mean(_crossing(magnitude, threshold, radio) - centre[:, 0]))


def timestamp_error_s(acc: Accumulator, radio: UwbRadioSpec, calibration: float) -> np.ndarray:
    """How much later than the true first arrival the chip timestamps each reception."""
    fp = leading_edge(acc.cir, radio)
    late_s: np.ndarray = (fp - calibration - acc.first_arrival_tap) * SAMPLE_PERIOD_S
    return late_s


def ds_twr_range(
    tof_s: np.ndarray,
    errors_s: tuple[np.ndarray, np.ndarray, np.ndarray],
    anchor_ppm: np.ndarray,
    tag_ppm: np.ndarray,
    radio: UwbRadioSpec,
) -> np.ndarray:
    """Asymmetric double-sided TWR (poll, response, final) as the chips compute it, metres.

    ``errors_s`` are the timestamp errors of the poll (at the tag), the response (at the
    anchor) and the final (at the tag). Each clock runs ``1 + ppm 1e-6`` fast; every timestamp
    is quantised to the chip's 15.65 ps.
    """
    ka, kt = 1.0 + anchor_ppm * 1e-6, 1.0 + tag_ppm * 1e-6
    e1, e2, e3 = errors_s

    def stamp(x: np.ndarray) -> np.ndarray:
        return np.round(x / TIMESTAMP_UNIT_S) * TIMESTAMP_UNIT_S

    t1 = np.zeros_like(tof_s)  # the anchor sends the poll at true time 0
    t2 = stamp(kt * (tof_s + e1))
    t3 = stamp(t2 + radio.reply_delay_s)  # the tag answers after its reply delay
    t3_true = t3 / kt
    t4 = stamp(ka * (t3_true + tof_s + e2))
    t5 = stamp(t4 + radio.reply_delay_s)
    t5_true = t5 / ka
    t6 = stamp(kt * (t5_true + tof_s + e3))
    ra, da, rb, db = t4 - t1, t5 - t4, t6 - t3, t3 - t2
    range_m: np.ndarray = SPEED_OF_LIGHT * (ra * rb - da * db) / (ra + rb + da + db)
    return range_m
