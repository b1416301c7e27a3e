"""pbdcell: a programming-by-demonstration welding cell.

The library holds the bus contract (`pbdcell.bus`) and every algorithm and codec as
pure functions; the services under `services/` are thin shells around it.
"""
__version__ = "0.1.0"
