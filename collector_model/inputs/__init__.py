"""Reading inputs: field and test tables (CSV), the machine specification, scenario TOML."""
