"""What a run means: the paper's summary metrics (nominal energy, crossings) and its plots."""
