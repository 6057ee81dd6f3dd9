"""pytest plugin (entry point ``pytest11``): the ``fusionstereo_check`` fixture.

    def test_my_cost(fusionstereo_check):
        fusionstereo_check("cost", MyCost())          # fails with the contract's messages
"""
import pytest


@pytest.fixture
def fusionstereo_check():
    # deferred: this module loads in every pytest session; hypothesis only when the fixture runs
    from .checks import check_plugin

    def run(kind, plugin, examples=None):
        return check_plugin(kind, plugin, examples).raise_if_failed()

    return run
