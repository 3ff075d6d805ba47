"""Probe: the 2-spinning-thread paper model with the worker pinned to CPU 2 and the caller to CPU 1."""
import os, sys
from transmpc_mjx.deploy import transmpc_onnx
original = transmpc_onnx.session_options
def pinned(threads=1, optimization="all", spin=False):
    options = original(threads, optimization, spin)
    if threads == 2:
        options.add_session_config_entry("session.intra_op_thread_affinities", "2")
    return options
transmpc_onnx.session_options = pinned
os.sched_setaffinity(0, {0})
from transmpc_mjx.cli.eval import main
sys.exit(main(sys.argv[1:]))
