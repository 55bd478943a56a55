"""Reports of benchmark and clearing runs: one self-contained HTML page per run (or per
pair of runs), read from the results folder alone."""
