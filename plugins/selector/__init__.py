"""Built-in selectors: winner takes all, a fuzzy rule base, semi-global matching."""
from fusionstereo import hookimpl

from .fuzzy import Fuzzy
from .sgm import SGM
from .wta import Argmax


@hookimpl
def register_selectors(register):
    for cls in (Argmax, Fuzzy, SGM):
        register(cls)
