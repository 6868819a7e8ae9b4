"""Reading inputs: text decoding and sniffing, column matching, units, field and test tables, machine spec, scenario TOML."""
