"""Floor 6: running many scenarios (batch of files, sweep files: parse, model, run, store,
plot)."""
