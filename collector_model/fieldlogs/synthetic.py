"""SYNTHETIC raw logs built from the calibrated model, with known truth, and the shipped example logs."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pacsv

from collector_model.defaults import FUEL_DENSITY_KG_PER_L as DEFAULT_FUEL_DENSITY_KG_PER_L
from collector_model.defaults import (
    FUEL_FLOWMETER_RANGE_L_PER_MIN,
    PRESSURE_SENSOR_RANGE_BAR,
    STUDY_LEVER_SPEEDS_RPM,
    STUDY_PUMP_PRESSURE_RANGE_BAR,
    STUDY_SPROCKET_TORQUE_RANGE_NM,
    STUDY_TRAVEL_SPEED_BANDS_M_PER_S,
)
from collector_model.fieldlogs.summary import _default_calibration
from collector_model.files import write_file
from collector_model.model import engine

#: Noise of the synthetic sensors (1 standard deviation), from article Table 3 and data/machine_spec.toml.
SYNTHETIC_NOISE = {
    "pump_pressure_bar": 0.005 * PRESSURE_SENSOR_RANGE_BAR[1],  # 0.5 % of the 250 bar range (+/- 1.25 bar)
    "pump_flow_l_per_min": 0.3,               # 0.4 % (+/- 0.3 L/min)
    "fuel_l_per_min": 0.0075 * FUEL_FLOWMETER_RANGE_L_PER_MIN[1],  # 0.75 % of the 4 L/min range, each line
    "encoder_pulses_per_rev": 3600,           # sprocket speed: pulse counting per sample
    "engine_speed_rpm": 4.0,                  # photodetector: one pulse per revolution, period jitter
    "sprocket_torque_nm": 8.0,                # strain-gauge telemetry, each side
    "torque_ripple_fraction": 0.04,           # track-link ripple amplitude, fraction of the side torque
    "gps_m_per_s": 0.01,                      # GNSS speed at 8 Hz
    "gps_rate_hz": 8.0,
}

_CSV_DECIMALS = {"time_s": 5, "engine_speed_rpm": 1, "sprocket_speed_left_rpm": 2, "sprocket_speed_right_rpm": 2,
                 "sprocket_torque_left_nm": 1, "sprocket_torque_right_nm": 1, "pump_pressure_bar": 1,
                 "pump_flow_l_per_min": 2, "fuel_supply_l_per_min": 3, "fuel_return_l_per_min": 3,
                 "travel_speed_m_per_s": 3}


def write_log_csv(frame, path=None):
    """Write a log DataFrame as CSV with the pyarrow writer, numbers rounded to sensor resolution.

    Parameters
    ----------
    frame : pandas.DataFrame
        Canonical log columns.
    path : str or Path, optional
        Destination, written whole or not at all (:func:`~collector_model.files.write_file`); the CSV bytes are
        returned when omitted.
    """
    cols = {}
    for c in frame.columns:
        v = frame[c]
        cols[c] = (pa.array(np.round(v.to_numpy(dtype=float), _CSV_DECIMALS[c])) if c in _CSV_DECIMALS
                   else pa.array(v.astype(str).to_numpy(dtype=object)))
    table = pa.table(cols)
    header = (",".join(table.column_names) + "\n").encode("utf-8")
    try:  # unquoted (smaller, like logger exports); texts holding a delimiter or quote are quoted
        sink = pa.BufferOutputStream()
        pacsv.write_csv(table, sink, write_options=pacsv.WriteOptions(include_header=False, quoting_style="none"))
    except pa.ArrowInvalid:
        sink = pa.BufferOutputStream()
        pacsv.write_csv(table, sink, write_options=pacsv.WriteOptions(include_header=False, quoting_style="needed"))
    data = header + sink.getvalue().to_pybytes()
    if path is None:
        return data
    write_file(path, data)
    return None


@dataclass(frozen=True)
class SyntheticLog:
    """A synthetic raw log and the ground truth of its conditions.

    Attributes
    ----------
    log : pandas.DataFrame
        Canonical log columns (``time_s`` ... ``travel_speed_m_per_s``, ``field``, ``label``).
    truth : pandas.DataFrame
        One row per condition: :data:`SUMMARY_COLUMNS` from
        ``simulate_at_travel_speed`` at the settled engine speed, plus ``label``,
        ``set_engine_speed_rpm``, ``displacement_ratio``, ``load_on_s``, ``steady_from_s``,
        ``load_off_s``, ``cavitation`` and ``spikes``.
    spikes : numpy.ndarray of bool
        Samples of the fuel supply channel carrying an injected cavitation spike.
    sampling_rate_hz : float
        [Hz]
    noise : dict
        Sensor noise used (:data:`SYNTHETIC_NOISE`, or zeros when noise was off).
    jams : pandas.DataFrame or None
        With dynamics: the stone jams injected (``start_s``, ``duration_s``, ``label``).
    """

    log: pd.DataFrame
    truth: pd.DataFrame
    spikes: np.ndarray
    sampling_rate_hz: float
    noise: dict
    jams: pd.DataFrame | None = None

    def to_csv(self, path=None):
        """CSV of the log (see :func:`write_log_csv`); bytes when no path is given."""
        return write_log_csv(self.log, path)


def synthetic_conditions(seed=0, n_conditions=6, field="S1"):
    """Random field conditions like the study's (:data:`~collector_model.defaults.STUDY_LEVER_SPEEDS_RPM` and the
    other ``STUDY_*`` ranges of :mod:`collector_model.defaults`).

    Parameters
    ----------
    seed : int
        Random seed [-].
    n_conditions : int
        Number of conditions [-].
    field : str
        Field label.

    Returns
    -------
    pandas.DataFrame
        ``label, set_engine_speed_rpm [rpm], travel_speed_m_per_s [m/s], pump_pressure_bar [bar],
        sprocket_torque_nm [N m], left_share [-], steady_s [s], pause_s [s], cavitation [bool]``.
    """
    rng = np.random.default_rng(seed)
    k = int(n_conditions)
    levels = np.array(STUDY_LEVER_SPEEDS_RPM)
    bands = np.array(STUDY_TRAVEL_SPEED_BANDS_M_PER_S)
    combo = rng.permutation(np.arange(9))
    combo = np.concatenate([combo, rng.integers(0, 9, max(0, k - 9))])[:k]
    set_speed = levels[combo // 3] + rng.uniform(-40, 40, k)
    travel = bands[combo % 3] + rng.uniform(0.02, 0.08, k)
    return pd.DataFrame({
        "label": [f"{field}-{i + 1}" for i in range(k)],
        "set_engine_speed_rpm": set_speed,
        "travel_speed_m_per_s": travel,
        "pump_pressure_bar": rng.uniform(*STUDY_PUMP_PRESSURE_RANGE_BAR, k),
        "sprocket_torque_nm": rng.uniform(*STUDY_SPROCKET_TORQUE_RANGE_NM, k),
        "left_share": rng.uniform(0.47, 0.53, k),
        "steady_s": rng.uniform(32.0, 42.0, k),
        "pause_s": rng.uniform(6.0, 9.0, k),
        "cavitation": rng.random(k) < 0.5,
    })


def _hold(values, events):
    """Sample-and-hold: each sample takes ``values`` at the latest event index (vectorised)."""
    idx = np.where(events, np.arange(values.size), 0)
    return values[np.maximum.accumulate(idx)]


def synthetic_log(seed=0, n_conditions=6, *, sampling_rate_hz=300.0, calibration=None, field="S1", conditions=None,
                  noise=True, droop_rpm_per_kw=12.0, settle_s=6.0, spike_rate_per_s=2.0, dynamics=None,
                  jams_per_condition=3):
    """A SYNTHETIC raw log built from the calibrated model, with known truth per condition.

    Each condition: a no-load pause in which the engine lever moves to its new setting, then
    the conveyors engage and the HST lever ramps the displacement up; the engine speed dips under
    the load (mechanical governor: second-order response, damping 0.45, 1.5 rad/s) and settles at
    ``set - droop * P_e``; after the steady part the machine stops. True powers and fuel come from
    :func:`collector_model.model.simulation.simulate_at_travel_speed` at the settled engine speed.
    Sensors: photodetector engine speed updated once per revolution with jitter, 3600 pulse/rev
    encoders counted per sample (speed quantisation), strain-gauge torque with noise and
    track-link ripple, pressure 0.5 % of 250 bar, flow 0.4 %, fuel flowmeters 0.75 % of 4 L/min
    on both lines, GPS speed updated at 8 Hz (steps); cavitation spikes on the fuel supply line in
    the conditions flagged ``cavitation`` (3-15 ms long, 0.3-1.5 L/min high).

    Parameters
    ----------
    seed : int
        Random seed [-].
    n_conditions : int, default 6
        Number of conditions when ``conditions`` is not given [-].
    sampling_rate_hz : float, default 300
        Log sampling rate [Hz].
    calibration : Calibration, optional
        Model the log is built from; the default calibration when omitted.
    field : str, default "S1"
        Field label written in the log.
    conditions : pandas.DataFrame, optional
        As returned by :func:`synthetic_conditions`.
    noise : bool, default True
        Sensor noise, quantisation, sample-and-hold and spikes; False gives the true signals.
    droop_rpm_per_kw : float, default 12
        Governor droop [rpm/kW].
    settle_s : float, default 6
        Time after load-on counted as settling in the truth's ``steady_from_s`` [s].
    spike_rate_per_s : float, default 2
        Cavitation spikes per second in flagged conditions [1/s].
    dynamics : EngineDynamics, optional
        When given, engine speed follows the dynamic model (:mod:`collector_model.model.dynamics`: this inertia,
        governor lag and the droop above) instead of the second-order response, and stone jams (pump pressure at
        relief for 0.3-0.8 s) are injected in the steady part of each condition. Off by default (the logs are
        then as before).
    jams_per_condition : int, default 3
        Stone jams per condition with ``dynamics`` [-].

    Returns
    -------
    SyntheticLog
    """
    from collector_model.model.simulation import Scenario, simulate, simulate_at_travel_speed

    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 1]))
    cal = calibration if calibration is not None else _default_calibration()
    cond = synthetic_conditions(seed, n_conditions, field) if conditions is None else conditions.reset_index(drop=True)
    fs = float(sampling_rate_hz)
    k = len(cond)
    scen = [Scenario(pump_pressure_bar=float(p), sprocket_torque_nm=float(tq))
            for p, tq in zip(cond["pump_pressure_bar"], cond["sprocket_torque_nm"], strict=True)]
    # Settled engine speed: N = N_set - droop * P_e(N, V), fixed point (contraction), per condition.
    n_f = cond["set_engine_speed_rpm"].to_numpy(dtype=float).copy()
    v_f = cond["travel_speed_m_per_s"].to_numpy(dtype=float)
    truth_sim = [None] * k
    for i in range(k):  # loop over conditions
        for _ in range(40):
            sim = simulate_at_travel_speed(n_f[i], v_f[i], cal, scen[i])
            n_f[i] = cond["set_engine_speed_rpm"].iloc[i] - droop_rpm_per_kw * float(sim.engine_power_kw)
        truth_sim[i] = simulate_at_travel_speed(n_f[i], v_f[i], cal, scen[i])
    x_f = np.array([float(r.displacement_ratio) for r in truth_sim])
    ph_in = np.array([float(r.hydraulic_input_power_kw) for r in truth_sim])
    pd_in = np.array([float(r.driving_input_power_kw) for r in truth_sim])
    # Timeline: pause (lever moved 1.0-2.5 s into it), load on, steady, stop.
    pause = cond["pause_s"].to_numpy(dtype=float)
    work = settle_s + 1.5 + cond["steady_s"].to_numpy(dtype=float)
    t_start = np.concatenate(([0.0], np.cumsum(pause + work)[:-1]))
    t_on = t_start + pause
    t_off = t_on + work
    total = t_off[-1] + 5.0
    n = int(np.ceil(total * fs))
    t = np.arange(n) / fs
    set_prev = np.concatenate(([cond["set_engine_speed_rpm"].iloc[0]], cond["set_engine_speed_rpm"].to_numpy()[:-1]))
    knots = lambda times, values: np.interp(t, np.ravel(times), np.ravel(values))  # noqa: E731
    n_set = knots(np.column_stack([t_start + 1.0, t_start + 2.5]),
                  np.column_stack([set_prev, cond["set_engine_speed_rpm"].to_numpy()]))
    ramp_x = [t_on, t_on + 1.5, t_off - 1.0, t_off]
    ramp_l = [t_on, t_on + 0.5, t_off - 0.5, t_off]
    one = np.ones(k)
    x_frac = knots(np.column_stack(ramp_x), np.column_stack([0 * one, one, one, 0 * one]))
    load = knots(np.column_stack(ramp_l), np.column_stack([0 * one, one, one, 0 * one]))
    seg = np.clip(np.searchsorted(t_start, t, side="right") - 1, 0, k - 1)
    x = x_frac * x_f[seg]
    p_ff = load * ph_in[seg] + x_frac * pd_in[seg]
    target = n_set - droop_rpm_per_kw * p_ff
    from scipy import signal  # here: reading and summarising logs never needs it (a third of their import time)

    zeta, wn = 0.45, 1.5
    b, a = signal.bilinear([wn**2], [1.0, 2 * zeta * wn, wn**2], fs)
    n_true = signal.lfilter(b, a, target - target[0]) + target[0]
    pressure = 2.0 + (cond["pump_pressure_bar"].to_numpy()[seg] - 2.0) * load
    torque = cond["sprocket_torque_nm"].to_numpy()[seg] * x_frac
    jams = None
    if dynamics is not None:
        n_true, p_dyn, pressure, jams = _dynamic_run(cal, cond, t, n_set, x, pressure, torque, t_on, settle_s,
                                                     droop_rpm_per_kw, dynamics, jams_per_condition, seed)
    # True signals from the model, per condition (scalar pressure/torque scenario each).
    q = np.zeros(n)
    v = np.zeros(n)
    n_d = np.zeros(n)
    p_e = np.zeros(n)
    bounds = np.searchsorted(t, np.concatenate((t_start, [np.inf])))
    for i in range(k):
        sl = slice(bounds[i], bounds[i + 1])
        sim = simulate(n_true[sl], x[sl], cal, scen[i])
        q[sl], v[sl], n_d[sl] = sim.pump_flow_l_per_min * load[sl], sim.travel_speed_m_per_s, sim.sprocket_speed_rpm
        p_e[sl] = sim.hydraulic_input_power_kw * load[sl] + sim.driving_input_power_kw
    if dynamics is not None:
        p_e = p_dyn
    fuel_kg_h = engine.fuel_rate(n_true, p_e, cal.willans)
    net_l_min = fuel_kg_h / DEFAULT_FUEL_DENSITY_KG_PER_L / 60.0
    supply = 0.12 * n_true / 1000.0 + 0.05  # feed pump delivery rises with engine speed [L/min]
    share = cond["left_share"].to_numpy()[seg]
    nz = SYNTHETIC_NOISE if noise else {key: 0.0 for key in SYNTHETIC_NOISE}
    spikes = np.zeros(n, dtype=bool)
    spike_add = np.zeros(n)
    if noise:
        gauss = lambda sd: rng.normal(0.0, sd, n)  # noqa: E731
        revs = np.cumsum(n_true / 60.0 / fs) + rng.random()
        events = np.diff(np.floor(revs), prepend=np.floor(revs[0])) > 0
        events[0] = True
        eng = _hold(n_true + gauss(nz["engine_speed_rpm"]), events)
        ppr = SYNTHETIC_NOISE["encoder_pulses_per_rev"]
        side_speed = []
        for _side in range(2):
            angle = np.cumsum(n_d / 60.0 / fs) + rng.random()
            counts = np.floor(angle * ppr)
            side_speed.append(np.diff(counts, prepend=np.floor((angle[0] - n_d[0] / 60.0 / fs) * ppr)) * fs * 60.0 / ppr)
        phase = np.cumsum(10.0 * n_d / 60.0 / fs) * 2 * np.pi
        ripple = nz["torque_ripple_fraction"]
        t_left = torque * share * (1 + ripple * np.sin(phase + rng.uniform(0, 2 * np.pi))) + gauss(nz["sprocket_torque_nm"])
        t_right = (torque * (1 - share) * (1 + ripple * np.sin(phase + rng.uniform(0, 2 * np.pi)))
                   + gauss(nz["sprocket_torque_nm"]))
        gps_events = np.diff(np.floor(t * nz["gps_rate_hz"]), prepend=-1.0) > 0
        gps = _hold(np.abs(v + gauss(nz["gps_m_per_s"])), gps_events)
        # Cavitation spikes: Poisson arrivals in flagged conditions while loaded, 1-4 samples long.
        cav = cond["cavitation"].to_numpy(dtype=bool)[seg] & (load > 0.99)
        n_spikes = rng.poisson(spike_rate_per_s * cav.sum() / fs)
        where = rng.choice(np.flatnonzero(cav), size=min(n_spikes, int(cav.sum())), replace=False) if cav.any() else []
        where = np.asarray(where, dtype=np.int64)
        lengths = np.maximum(1, np.round(rng.uniform(0.003, 0.015, where.size) * fs)).astype(np.int64)  # 3-15 ms
        marks = np.zeros(n + 1)
        np.add.at(marks, where, 1)
        np.add.at(marks, np.minimum(where + lengths, n), -1)
        spikes = np.cumsum(marks)[:n] > 0
        spike_add = np.where(spikes, rng.uniform(0.3, 1.5, n), 0.0)
        meas = {
            "engine_speed_rpm": eng,
            "sprocket_speed_left_rpm": side_speed[0], "sprocket_speed_right_rpm": side_speed[1],
            "sprocket_torque_left_nm": t_left, "sprocket_torque_right_nm": t_right,
            "pump_pressure_bar": pressure + gauss(nz["pump_pressure_bar"]),
            "pump_flow_l_per_min": np.maximum(q + gauss(nz["pump_flow_l_per_min"]), 0.0),
            "fuel_supply_l_per_min": supply + gauss(nz["fuel_l_per_min"]) + spike_add,
            "fuel_return_l_per_min": supply - net_l_min + gauss(nz["fuel_l_per_min"]),
            "travel_speed_m_per_s": gps,
        }
    else:
        meas = {
            "engine_speed_rpm": n_true, "sprocket_speed_left_rpm": n_d, "sprocket_speed_right_rpm": n_d,
            "sprocket_torque_left_nm": torque * share, "sprocket_torque_right_nm": torque * (1 - share),
            "pump_pressure_bar": pressure, "pump_flow_l_per_min": q, "fuel_supply_l_per_min": supply,
            "fuel_return_l_per_min": supply - net_l_min, "travel_speed_m_per_s": v,
        }
    label_codes = np.where((t >= t_on[seg]) & (t < t_off[seg]), seg, k)
    labels = pd.Categorical.from_codes(label_codes, categories=[*cond["label"].astype(str), ""])
    log = pd.DataFrame({"time_s": t, **meas})
    log["field"] = pd.Categorical.from_codes(np.zeros(n, dtype=np.int64), categories=[str(field)])
    log["label"] = labels
    truth = pd.DataFrame({
        "field": str(field),
        "engine_speed_rpm": n_f,
        "travel_speed_m_per_s": [float(r.travel_speed_m_per_s) for r in truth_sim],
        "pump_pressure_bar": cond["pump_pressure_bar"].to_numpy(dtype=float),
        "pump_flow_l_per_min": [float(r.pump_flow_l_per_min) for r in truth_sim],
        "sprocket_torque_nm": cond["sprocket_torque_nm"].to_numpy(dtype=float),
        "sprocket_speed_rpm": [float(r.sprocket_speed_rpm) for r in truth_sim],
        "hydraulic_power_kw": [float(r.hydraulic_power_kw) for r in truth_sim],
        "driving_power_kw": [float(r.driving_power_kw) for r in truth_sim],
        "fuel_rate_kg_per_h": [float(r.fuel_rate_kg_per_h) for r in truth_sim],
        "engine_power_kw": [float(r.engine_power_kw) for r in truth_sim],
        "label": cond["label"].astype(str).to_numpy(),
        "set_engine_speed_rpm": cond["set_engine_speed_rpm"].to_numpy(dtype=float),
        "displacement_ratio": x_f,
        "load_on_s": t_on, "steady_from_s": t_on + settle_s, "load_off_s": t_off,
        "cavitation": cond["cavitation"].to_numpy(dtype=bool),
        "spikes": np.bincount(seg[spikes & np.r_[True, ~spikes[:-1]]], minlength=k),
    })
    return SyntheticLog(log, truth, spikes, fs, dict(nz), jams)


def _dynamic_run(cal, cond, t, n_set, x, pressure, torque, t_on, settle_s, droop_rpm_per_kw, dynamics, per_condition,
                 seed):
    """Engine speed [rpm] and power [kW] from the dynamic model replaying the log's inputs, with stone jams at
    relief pressure in each condition's steady part; returns ``(speed, power, pressure, jams)``."""
    from collector_model.model.dynamics import powertrain
    from collector_model.model.governor import GovernorDroop
    from collector_model.model.integration import replay_series
    from collector_model.model.shaft import shaft_power
    from collector_model.model.transient_inputs import LoggedSeries

    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 2]))
    k = len(cond)
    steady = cond["steady_s"].to_numpy(dtype=float)
    # jams spread over the steady part, each followed by at least 3 s without another
    slots = np.sort(rng.uniform(0.0, 1.0, (k, per_condition)), axis=1)
    span = np.maximum(steady - 4.0 * per_condition, 0.0)
    start = (t_on + settle_s + 1.5)[:, None] + slots * span[:, None] + 4.0 * np.arange(per_condition)[None, :]
    duration = rng.uniform(0.3, 0.8, (k, per_condition))
    jam = np.zeros(t.size, dtype=bool)
    for s0, d in zip(start.ravel(), duration.ravel(), strict=True):
        jam |= (t >= s0) & (t < s0 + d)
    train = powertrain(cal, GovernorDroop(float(droop_rpm_per_kw), 0.0, (0.0, 1e5)), dynamics=dynamics)
    pressure = np.where(jam, train.relief_pressure_bar, pressure)
    series = LoggedSeries(t, pump_pressure_bar=pressure, sprocket_torque_nm=torque, displacement_ratio=x,
                          set_engine_speed_rpm=n_set)
    res = replay_series(train, series, n_set[0], step_s=t[1] - t[0], segment_s=10.0, warmup_s=4.0)
    jams = pd.DataFrame({"label": np.repeat(cond["label"].astype(str).to_numpy(), per_condition),
                         "start_s": start.ravel(), "duration_s": duration.ravel()})
    return res.engine_speed_rpm, shaft_power(res.engine_torque_nm, res.engine_speed_rpm), pressure, jams


#: The example logs shipped in data/ (file name, seed offset, conditions, sampling rate, field).
EXAMPLE_LOGS = (("example_log_synthetic_1.csv", 0, 3, 300.0, "S1"),
                ("example_log_synthetic_2.csv", 1, 6, 100.0, "S2"))


def write_example_logs(out_dir, seed=0, calibration=None):
    """Write the two SYNTHETIC example logs and their ground truth to a directory.

    Parameters
    ----------
    out_dir : str or Path
        Directory (created when missing).
    seed : int, default 0
        Base random seed; the files use ``seed`` and ``seed + 1``.
    calibration : Calibration, optional
        Model the logs are built from; the default calibration when omitted.

    Returns
    -------
    list of Path
        The files written: the logs and ``example_log_truth_synthetic.csv``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written, truths = [], []
    for file_name, offset, k, rate, fld in EXAMPLE_LOGS:
        syn = synthetic_log(seed + offset, k, sampling_rate_hz=rate, calibration=calibration, field=fld)
        syn.to_csv(out / file_name)
        written.append(out / file_name)
        truths.append(syn.truth.assign(source=file_name))
    truth_path = out / "example_log_truth_synthetic.csv"
    write_file(truth_path, pd.concat(truths, ignore_index=True).to_csv(index=False, float_format="%.6g"))
    written.append(truth_path)
    return written
