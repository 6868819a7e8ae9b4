"""The study's numbers the tool falls back on where neither the user nor the machine specification gives one.

Source: Min et al., Actuators 2026, 15(1), 8 (see data/README.md). The study's machine itself is
``data/machine_spec.toml``; this module holds the few of its numbers that act as defaults elsewhere,
each named once so that no study literal is scattered through the code. It also names the tool's own default
limits of the design optimiser and the engine sizing, which the science and the command line's help both show.
"""

#: Engine speeds searched for the fuel-optimal operating point [rpm]: the study engine's maximum-torque
#: speed to its rated speed (Table 5), the band in which the study operated the collector.
ENGINE_SPEED_SEARCH_RPM = (1700.0, 2600.0)

#: Density of diesel fuel [kg/L], converting volumetric fuel rates and litres per hectare.
FUEL_DENSITY_KG_PER_L = 0.835
#: Plausible fuel densities [kg/L]: above the first, at most the second.
FUEL_DENSITY_RANGE_KG_PER_L = (0.5, 1.2)

#: Range of the study's pump pressure sensor [bar] (Table 3); measured pressures above it are refused.
PRESSURE_SENSOR_RANGE_BAR = (0.0, 250.0)
#: Range of the study's hydraulic flowmeter [L/min] (Table 3); measured flows above it are refused.
HYDRAULIC_FLOWMETER_RANGE_L_PER_MIN = (0.7, 70.0)
#: Range of the study's fuel flowmeters [L/min] (Table 3), each of the supply and return lines.
FUEL_FLOWMETER_RANGE_L_PER_MIN = (0.0, 4.0)
#: Highest working or relief pressure a scenario or a map may ask for [bar] (gear pumps' rating).
MAX_HYDRAULIC_PRESSURE_BAR = 400.0

#: The study machine's relief valve setting [bar] (Table 2) and working width [m] (Table 1), for a machine
#: specification that gives none.
RELIEF_PRESSURE_BAR = 220.0
WORKING_WIDTH_M = 1.24
#: Flow of a variable pump in a scenario as a share of the machine's fixed pump at its reference engine speed [-],
#: when neither the scenario nor the machine specification gives one (the study: 20 of 25.3 L/min, above the 17.6
#: its fields ran at).
VARIABLE_PUMP_FLOW_SHARE = 0.8

#: The study's field conditions (Tables 4 and 6), from which synthetic logs draw theirs: engine lever settings
#: [rpm], travel-speed bands [m/s] (each condition 0.02-0.08 m/s above its band), pump pressures [bar] and total
#: sprocket torques [N m].
STUDY_LEVER_SPEEDS_RPM = (2000.0, 2300.0, 2600.0)
STUDY_TRAVEL_SPEED_BANDS_M_PER_S = (0.1, 0.2, 0.3)
STUDY_PUMP_PRESSURE_RANGE_BAR = (140.0, 152.0)
STUDY_SPROCKET_TORQUE_RANGE_NM = (641.0, 788.0)

#: Rotating inertia reflected to the crankshaft per litre of engine displacement [kg m2/L] and, without a
#: displacement, for the whole machine [kg m2]: ASSUMPTIONS of the dynamic model (typical of small industrial
#: diesels with flywheel, gear pump and HST pump; about 0.2 kg m2 for the study's 1.65 L engine), used until
#: an inertia is specified or identified from engine-speed responses in raw logs.
ROTATING_INERTIA_KG_M2_PER_L = 0.12
ROTATING_INERTIA_KG_M2 = 0.2
#: First-order lag of a mechanical governor's fuel rack [s]: an ASSUMPTION of the dynamic model (flyweights and
#: injection pump rack), used until specified or identified from raw logs.
GOVERNOR_TIME_CONSTANT_S = 0.1

#: Default largest load factor of the design optimiser [-]: a reserve for slopes, crop surges and relief events.
MAX_LOAD_FACTOR = 0.85
#: Default limits of the engine sizing: the smallest torque reserve ``1 - load factor`` over the work profile [-],
#: the shortest longest-jam-survived over it [s] and the largest speed sag of the sizing jam [rpm].
SIZING_MIN_TORQUE_RESERVE = 0.15
SIZING_MIN_STALL_MARGIN_S = 1.0
SIZING_MAX_SAG_RPM = 300.0
