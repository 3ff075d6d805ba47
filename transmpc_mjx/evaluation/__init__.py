"""Evaluation studies: closed loop, open-loop accuracy against IPOPT, run time, reports."""
