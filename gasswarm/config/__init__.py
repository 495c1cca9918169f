"""Scenario configuration: YAML file -> validated pydantic model -> constructors.

`load_scenario(path)` is the only way in (`loader.py`). Every mistake becomes a ConfigError
whose message names the file, the field, the value and what is allowed; the CLI prints it
without a traceback. One module per section of the YAML: `plumes`, `sensors`, `controllers`,
`autopilot`, `vehicle`, `flight`, `safety`, and `scenario` on top. Each model's `build()` makes
the object it describes from the layers below (sim, controllers, can, mavlink, core); the
bridge's runner wires those objects into a flight.
"""

from gasswarm.config.base import ConfigError
from gasswarm.config.loader import format_validation_error, load_model, load_scenario, parse_scenario, read_yaml
from gasswarm.config.scenario import ScenarioConfig

__all__ = ["ConfigError", "ScenarioConfig", "format_validation_error", "load_model", "load_scenario",
           "parse_scenario", "read_yaml"]
