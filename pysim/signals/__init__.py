"""Signal helpers for any plant family: interpolated crossings and time plots."""
