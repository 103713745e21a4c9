"""Generic analysis tools for any plant family: signal crossings and time plots."""
