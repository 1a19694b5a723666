"""Floor 2: the simulation (ADC, resolver, motion, plant, metrics, the jitted event loop,
ranges collection, the model and its driver, the process pool)."""
