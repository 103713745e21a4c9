"""acrobot-cosim's Python side: the 500 Hz co-simulation master, the VNHC controller and
supervisors, and the analysis of the paper's results."""
