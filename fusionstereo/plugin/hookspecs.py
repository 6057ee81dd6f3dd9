"""The hooks a fusionstereo plugin may implement: one per plugin kind.

Each hook receives ``register``, a callback taking plugin classes (or instances with the same
attributes); call it once per plugin. A class has ``name``, ``summary``, ``parameters`` (a dict
of :class:`fusionstereo.params.Param`) and the methods of its kind (see docs/hooks.md).
"""
import pluggy

hookspec = pluggy.HookspecMarker("fusionstereo")


@hookspec
def register_equalisers(register):
    """Register equalisers: make the views the costs see alike where the pair's views differ."""


@hookspec
def register_costs(register):
    """Register matching costs: similarity in [0, 1] per (support region, disparity)."""


@hookspec
def register_segmenters(register):
    """Register segmenters: label the left image into about N regions."""


@hookspec
def register_rulebases(register):
    """Register fuzzy rule bases: variables, terms, rules, operators and defuzzifier."""


@hookspec
def register_fusers(register):
    """Register fusers: turn named score arrays into the named inputs of a selector."""


@hookspec
def register_selectors(register):
    """Register selectors: pick one disparity per region from the fused inputs."""


@hookspec
def register_refiners(register):
    """Register refiners: post-process a disparity map."""


@hookspec
def register_matchers(register):
    """Register matchers: whole stereo methods taking a pair and a disparity range."""


@hookspec
def register_datasets(register):
    """Register datasets: named stereo pairs with ground truth."""


@hookspec
def register_conditions(register):
    """Register radiometric conditions: a change applied to one view."""


@hookspec
def register_designs(register):
    """Register experimental designs: runs in coded and natural units."""


@hookspec
def register_analyses(register):
    """Register analyses: tables and figures computed from a design's results."""


@hookspec
def register_executors(register):
    """Register executors: where the runs of a study execute."""
