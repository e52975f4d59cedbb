"""Analysis: aggregation across seeds and plots."""
