"""Test kit for plugin authors: hypothesis strategies and contract checks.

    from fusionstereo.testing import check_cost
    check_cost(MyCost()).raise_if_failed()     # contract + every declared invariance

Installed as a pytest plugin too: the ``fusionstereo_check`` fixture runs these checks.
docs/testing.md documents the checks and each strategy.
"""
from .checks import (
                     CheckReport,
                     check_cost,
                     check_design,
                     check_equaliser,
                     check_installed,
                     check_plugin,
                     check_rulebase,
                     check_segmenter,
)
from .modules import plugin_module
from .strategies import (
                         PATCHES,
                         grid_segmentation,
                         radiometric_transforms,
                         stereo_pairs,
                         stereo_pairs_with_patches,
                         supports,
                         textured_images,
)

__all__ = ["CheckReport", "check_cost", "check_segmenter", "check_rulebase", "check_design",
           "check_equaliser", "check_plugin", "check_installed", "textured_images", "stereo_pairs",
           "stereo_pairs_with_patches", "PATCHES", "radiometric_transforms", "supports",
           "grid_segmentation", "plugin_module"]
