"""The acrobot and its VNHC: dynamics for the controller, the constraint controller, the
energy-regulation supervisors and initial states on the constraint manifold."""
