"""The scenario: its model (frozen dataclasses, one declaration per key: :mod:`.model`), the
parser that validates a TOML file into it (:mod:`.load`, :mod:`.parse`, :mod:`.pulse_train`),
the JSON Schema and key reference derived from the declarations (:mod:`.schema`) and
the scenario families of the studies (:mod:`.studies`)."""

from statetime.scenario.load import (
    bundled_scenarios,
    load_scenario,
    parse_assignment,
    scenario_from_dict,
    scenario_path,
    to_toml,
    with_settings,
)
from statetime.scenario.model import Scenario

__all__ = [
    "Scenario", "bundled_scenarios", "load_scenario", "parse_assignment", "scenario_from_dict", "scenario_path",
    "to_toml", "with_settings",
]  # fmt: skip
