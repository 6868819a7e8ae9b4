"""Raw field logs: reading, channels, filters, steady windows, summaries, synthetic logs."""
