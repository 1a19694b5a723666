"""Floor 4: what runs write (the output rule, summaries and tables, plots, golden vectors,
range reports, trace export)."""
