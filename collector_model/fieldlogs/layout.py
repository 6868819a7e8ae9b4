"""What an archive run knows before it reads a log: the formats by file ending and the summary's columns.

Kept apart from the readers (pyarrow, the header matching) and the summary (the model, scipy), so that
finding the logs of an archive and answering a rerun from the cache import neither.
"""

#: File name endings of the log formats read, and the format each means.
LOG_FORMATS = {".csv": "csv", ".txt": "csv", ".tsv": "csv", ".parquet": "parquet", ".pq": "parquet",
               ".feather": "feather", ".arrow": "feather", ".mf4": "mdf", ".mdf": "mdf"}

#: Columns of a log summary shared with the field-test dataset, in its order.
SUMMARY_COLUMNS = ("field", "engine_speed_rpm", "travel_speed_m_per_s", "pump_pressure_bar", "pump_flow_l_per_min",
                   "sprocket_torque_nm", "sprocket_speed_rpm", "hydraulic_power_kw", "driving_power_kw",
                   "fuel_rate_kg_per_h", "engine_power_kw")
