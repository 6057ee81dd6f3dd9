"""The matching engine: pipeline, support and aggregation, stage cache, data types, metrics,
input and output, named conditions, and the comparison of methods."""
