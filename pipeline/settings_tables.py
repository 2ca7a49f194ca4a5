"""The settings tree's small tables: records, band, ensemble, diagnose and hand windows.

Each table is a frozen dataclass with the defaults the tool has always used and the checks that
name the key and what is allowed (``SettingsError``). ``pipeline.settings.Settings`` nests them with
``[detection]`` (``ingest.signals.DetectionOptions``) and ``[estimator]``
(``pipeline.settings_estimator``), and hashes them whole; the tables live apart from the tree so
that each is read on its own, and the tree's module is the tree (its hash, its TOML, its edits).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from .settings_file import SettingsError

TrimMode = Literal["endpoints", "mean", "linear"]
Interpolation = Literal["linear", "pchip", "makima", "cubic"]


def positive(obj: Any, *names: str) -> None:
    """SettingsError unless every option ``names`` of ``obj`` is positive."""
    for name in names:
        if not getattr(obj, name) > 0:
            raise SettingsError(f"{name}={getattr(obj, name)!r} must be positive")


@dataclass(frozen=True, kw_only=True)
class RecordOptions:
    """How a detected maneuver becomes an analysis record.

    Parameters
    ----------
    rate_hz : float
        Common grid the channels are resampled to [Hz].
    interpolation : {"makima", "pchip", "linear", "cubic"}
        ``ingest.signals.resample``'s interpolant.
    max_gap_s : float or None
        A record never spans a gap longer than this in alpha, q or de [s]: it is cut to the
        stretch that holds the input, or rejected with the gap in its reason. None: three
        sample intervals of the slowest of the three. Shorter gaps are bridged by a straight
        line and reported as the record's ``filled_fraction``.
    lead_s : float
        Quiet trim kept before the input [s]: the trim removal averages the first and last
        ``trim_end_s`` of the record, which must not reach into the input.
    max_record_s : float
        Longest record [s]. After the input a record keeps the log's data until the next
        maneuver, a gap or this length, whichever comes first: the quiet response after the
        input gives the low-frequency lines (1/T) a slow aircraft's short period needs, and
        on the JSBSim fleet longer records fit better (J3Cub 3211, M_q: 4.8 s +32 %, 7.8 s
        +8 %, 12.3 s -2 %). What it costs: quiet data adds lines of noise, so a weak model
        error spreads over more lines and is harder to locate in one band (diagnose).
    neighbour_margin_s : float
        A record ends this long before the next maneuver's window starts [s].
    min_samples : int
        Records with fewer samples are rejected as too short to identify [-].
    trim_mode : {"endpoints", "mean", "linear"}
        Trim removal before the Fourier transform (``ingest.signals.remove_trim``).
    trim_end_s : float
        Length of each end averaged by the ``"endpoints"`` trim removal [s].
    airspeed_time : bool
        Transform the record on the airspeed's own time (``pipeline.speed_time``) where it has an
        airspeed: the model's derivatives are those of the record's mean speed while the speed drifts.
    """

    rate_hz: float = 50.0
    interpolation: Interpolation = "makima"
    max_gap_s: float | None = None
    lead_s: float = 1.5
    max_record_s: float = 60.0
    neighbour_margin_s: float = 0.25
    min_samples: int = 20
    trim_mode: TrimMode = "endpoints"
    trim_end_s: float = 0.5
    airspeed_time: bool = True

    def __post_init__(self) -> None:
        positive(self, "rate_hz", "max_record_s", "min_samples", "trim_end_s")
        if self.max_gap_s is not None and not self.max_gap_s > 0:
            raise SettingsError(f"max_gap_s={self.max_gap_s!r} must be positive [s] (or left out for the default)")
        if self.lead_s < 0 or self.neighbour_margin_s < 0:
            raise SettingsError(f"lead_s={self.lead_s!r} and neighbour_margin_s={self.neighbour_margin_s!r} "
                                "must not be negative")


@dataclass(frozen=True, kw_only=True)
class BandOptions:
    """The frequency band of each maneuver.

    Parameters
    ----------
    fixed_hz : (float, float) or None
        A fixed band [Hz]; None picks it per maneuver from the input power.
    max_hz : float
        Upper limit of an automatic band [Hz]: above about 2.5 Hz the autopilots' alpha
        (10-20 Hz) and the short period's response carry little.
    search_min_hz : float
        Lowest frequency of the grid the band is searched on [Hz].
    search_points : int
        Points of that grid, from ``search_min_hz`` to ``max_hz`` [-].
    min_power_fraction : float
        Input power floor relative to its peak [-] (``ingest.signals.auto_band``).
    min_cycles : float
        Lowest usable frequency in cycles per record [-]: f >= min_cycles / T.
    bridge_cells : float
        Dips in the input power narrower than this many resolution cells 1/T are bridged
        (the gaps between a multisine's lines) [-].
    min_freqs_per_param : int
        A band must hold at least this many frequencies per free parameter [-].
    over_phugoid : float
        The 2-state fits' band starts at no less than this many times the phugoid's frequency
        (Lanchester's sqrt(2) g / U at the aircraft file's speed) [-]; 0 (the default) leaves the band
        to the input and ``min_cycles``. Below about 4 times it the phugoid's share of the pitch rate,
        which the 2-state model leaves out, exceeds about 5 % (0.78 (omega_ph / omega)^2 on JSBSim's
        fleet). Measured with 4 over 6 noise seeds of the fleet: the c172p's and DHC6's chirps lose
        their bias (the DHC6's CLde -11 -> -3 %, covered in 23 of 24 pairs against 20), but the J3Cub's
        chirp fits, flagged model-inadequate by those low lines, pass and miss: coverage 88.2 % against
        89.2 % (94.0 against 93.6 % without the J3Cub). Not where the phugoid is fitted.
    """

    fixed_hz: tuple[float, float] | None = None
    max_hz: float = 2.5
    search_min_hz: float = 0.02
    search_points: int = 400
    min_power_fraction: float = 0.05
    min_cycles: float = 2.0
    bridge_cells: float = 2.0
    min_freqs_per_param: int = 2
    over_phugoid: float = 0.0

    def __post_init__(self) -> None:
        positive(self, "max_hz", "search_min_hz", "min_cycles", "bridge_cells", "min_freqs_per_param")
        if not 0 <= self.over_phugoid < float("inf"):
            raise SettingsError(f"over_phugoid={self.over_phugoid!r} must be 0 (off) or a positive multiple of the "
                                "phugoid's frequency")
        if self.search_points < 2:
            raise SettingsError(f"search_points={self.search_points!r} must be at least 2")
        if not 0 < self.min_power_fraction < 1:
            raise SettingsError(f"min_power_fraction={self.min_power_fraction!r} must lie in (0, 1)")
        if self.fixed_hz is not None:
            object.__setattr__(self, "fixed_hz", tuple(map(float, self.fixed_hz)))
            if not 0 <= self.fixed_hz[0] < self.fixed_hz[1]:
                raise SettingsError(f"fixed_hz={self.fixed_hz!r} must be (low, high) with 0 <= low < high [Hz]")


@dataclass(frozen=True, kw_only=True)
class EnsembleOptions:
    """The ensemble's statistics (``pipeline.ensemble_stats``).

    Parameters
    ----------
    alpha : float
        Test level of the verdicts "present" [-].
    ratio_level : float
        Confidence level of the ensemble / reported std ratio's interval [-].
    speed_bin_mps : float
        Width of the airspeed bins that make the flight-condition groups [m/s].
    keep_flagged : bool
        Keep flagged fits (on a bound, not converged, percent fit below
        ``estimator.min_fit_percent``) in the statistics; by default they are left out and
        counted in the summary (``--keep-flagged``).
    """

    alpha: float = 0.01
    ratio_level: float = 0.95
    speed_bin_mps: float = 3.0
    keep_flagged: bool = False

    def __post_init__(self) -> None:
        positive(self, "speed_bin_mps")
        for name in ("alpha", "ratio_level"):
            if not 0 < getattr(self, name) < 1:
                raise SettingsError(f"{name}={getattr(self, name)!r} must lie in (0, 1)")


@dataclass(frozen=True, kw_only=True)
class DiagnoseOptions:
    """The discrepancy workflow (``model.diagnose``).

    Parameters
    ----------
    alpha : float
        Significance of an added effect, before the Bonferroni correction [-].
    adequate_within : float
        The named model is adequate when its misfit is within this many times the noise in
        every output and band [-] (1 is noise only; the noise estimate is good to some 20 %).
    speed_share : float
        A maneuver whose slow airspeed change carries this share of its lift change or more
        (2 dU/U CL0 against CLa dalpha, the lift equation's two terms) brings the lines down to the
        phugoid into the diagnosis [-]; default 0.05. The 2-state model's band floor keeps them out,
        so the coupling to speed, which biases the short-period fit, would never be seen there.
    """

    alpha: float = 0.01
    adequate_within: float = 1.5
    speed_share: float = 0.05

    def __post_init__(self) -> None:
        if not 0 < self.alpha < 1:
            raise SettingsError(f"alpha={self.alpha!r} must lie in (0, 1)")
        if not 1 <= self.adequate_within < 100:  # below 1 would ask a model to beat the noise
            raise SettingsError(f"adequate_within={self.adequate_within!r} must lie in [1, 100)")
        if not self.speed_share > 0:
            raise SettingsError(f"speed_share={self.speed_share!r} must be positive")


#: A hand window as the settings keep it: (log path, start, end [s], input label or "", where it was
#: given, clock: "first" for seconds from the log's first sample, "log" for seconds on the log's own
#: clock). ``pipeline.windows.HandWindow`` is its object.
WindowItem = tuple[str, float, float, str, str, str]


@dataclass(frozen=True, kw_only=True)
class HandOptions:
    """Maneuvers by hand: windows given instead of detection, and vetting overruled.

    Parameters
    ----------
    windows : tuple of (log, t_start_s, t_end_s, label, origin, clock)
        Hand windows (``--window``, ``--windows FILE.csv``; see ``pipeline.windows``): for a
        log named here they replace detection. Times in seconds from the log's first sample,
        as inspect prints them (clock "first", the default of an item without one), or on the
        log's own clock (clock "log": TimeUS, time_boot_ms, the ULog timestamp, in seconds).
    force : bool
        Keep maneuvers that fail vetting; the reasons become warnings on their results.
    """

    windows: tuple[WindowItem, ...] = ()
    force: bool = False

    def __post_init__(self) -> None:
        items = tuple((str(w[0]), float(w[1]), float(w[2]), str(w[3]), str(w[4]), str(w[5]) if len(w) > 5 else "first")
                      for w in self.windows)
        object.__setattr__(self, "windows", tuple(sorted(items)))
        for log, a, b, _, origin, clock in items:
            if not b > a:
                raise SettingsError(f"window {a:g}:{b:g} of {log} ({origin}) must have end > start")
            if clock not in ("first", "log"):
                raise SettingsError(f"window {a:g}:{b:g} of {log} ({origin}): clock {clock!r}; allowed: first, log")
