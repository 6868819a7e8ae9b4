"""Reading inputs: text decoding and sniffing, column matching, units, field and test tables, machine spec, scenario TOML.

The public names are imported from their modules when first used (PEP 562): importing one module of the package
(the tables' types, the embedded data) runs neither the tables' readers (pandas) nor the model under them.
"""

import importlib

#: Module of the package -> the public names it holds (not ``work_profile()``, which shares its module's name: a
#: package attribute would be the function or the module depending on what was imported first).
_NAMES = {
    "columns": ("header_key", "match_headers", "normalise_header"),
    "dataset_types": ("DATASET_TYPES", "DEFAULT_FUEL_DENSITY_KG_PER_L", "FIELD_TESTS", "FULL_LOAD_CURVE",
                      "HST_REFERENCE", "HYDRAULIC_TESTS", "NO_LOAD_FUEL", "UNIT_CHOICES", "Column", "DatasetType"),
    "datasets": ("LOADERS", "Datasets", "default_datasets", "load_dataset", "load_field_tests",
                 "load_full_load_curve", "load_hst_reference_curve", "load_hydraulic_tests", "load_no_load_fuel",
                 "loader_options", "match_columns", "read_csv_text", "template_csv"),
    "embedded": ("DATA_DIR", "embedded_data_dir"),
    "scenarios": ("SCENARIO_KEYS", "load_scenario", "scenario_from_dict", "scenario_key_reference",
                  "scenario_to_toml"),
    "spec": ("MACHINE_SPEC_FILE", "MachineSpec", "study_machine"),
    "text": ("NULL_VALUES", "decode_text", "header_cells", "sniff_format", "source_bytes", "source_name",
             "utf8_bytes"),
    "units": ("QUANTITIES", "Unit", "check_fuel_density", "column_units", "conversion_factor", "header_unit",
              "quantity_of", "reading_unit", "unit_aliases", "unit_from_header"),
    "work_profile": ("EXAMPLE_PROFILE", "PROFILE_COLUMNS", "WorkProfile", "default_min_flow_l_per_min",
                     "read_work_profile"),
}
_MODULE_OF = {name: module for module, names in _NAMES.items() for name in names}

__all__ = sorted(_MODULE_OF)


def __getattr__(name):
    if name not in _MODULE_OF:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_MODULE_OF[name]}"), name)
    globals()[name] = value  # found once: later lookups skip __getattr__
    return value


def __dir__():
    return sorted({*globals(), *__all__})
