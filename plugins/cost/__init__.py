"""Built-in matching costs."""
from fusionstereo import hookimpl

from .census import Census, Rank
from .correlation import NCC, ZNCC
from .difference import BT, SAD, SSD, GradientSAD
from .mutual_information import NMI

ALL = (NCC, ZNCC, NMI, GradientSAD, SAD, SSD, Census, Rank, BT)


@hookimpl
def register_costs(register):
    for cls in ALL:
        register(cls)
