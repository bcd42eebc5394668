"""Dual-user force-feedback teleoperation under network delay (Huang & Ishibashi 2024): the slave terminal
(``slave.py``), the operator model (``operator.py``) and the paper report (``hil report force_feedback``)."""
