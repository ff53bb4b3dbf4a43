import re

import pandas as pd

from rtahs.report.parts import markdown_table as _markdown_table


def test_markdown_table_escapes_pipes_inside_cells():
    table = _markdown_table(pd.DataFrame({"quantity": ["max |delay| (ms)", "NRMS (%)"], "ours": [23.98, 0.345]}))
    rows = table.strip().splitlines()
    assert "max \\|delay\\| (ms)" in rows[2]
    cell_borders = [len(re.findall(r"(?<!\\)\|", row)) for row in rows]
    assert cell_borders == [3, 3, 3, 3]  # every row has the header's two cells


def test_departures_list_each_steps_settings_that_differ_from_the_default_rig():
    from rtahs.config import ControllerConfig, RigConfig
    from rtahs.report.document import _departures

    rig, controller = RigConfig().model_dump(mode="json"), ControllerConfig().model_dump(mode="json")
    slow = RigConfig().model_dump(mode="json")
    slow["motor"]["transport_delay_ms"] = 20.0
    campaign = {"steps": [{"name": "as_thesis", "rig": rig, "controller": controller},
                          {"name": "slow_motor", "rig": slow, "controller": controller}]}
    departures = _departures(campaign)
    assert departures.to_dict("records") == [{"step": "slow_motor", "setting": "rig.motor.transport_delay_ms", "value": "20.0",
                                              "default": "14.0"}]
    assert _departures({"steps": [campaign["steps"][0]]}).empty


def test_departures_show_what_a_grid_varies_and_long_values_on_one_line():
    from rtahs.config import RigConfig
    from rtahs.report.document import _departures

    faults = [{"kind": "sensor_spike", "at_s": 1.0, "duration_s": 0.01, "channel": "load_cell_lift", "magnitude": 50.0}] * 3
    rig = RigConfig().model_dump(mode="json") | {"faults": faults}
    campaign = {"steps": [{"name": "viv", "rig": rig, "controller": {},
                           "grid": {"product": {"rig.kind": ["conventional", "simulated"], "params.mass_kg": [15.0]}}}]}
    rows = _departures(campaign).set_index("setting")
    assert rows.loc["rig.kind", "value"] == "varied by the grid: [conventional, simulated]"
    assert rows.loc["rig.kind", "default"] == "simulated"
    assert "params.mass_kg" not in rows.index  # a parameter, not the rig
    assert "\n" not in rows.loc["rig.faults", "value"] and rows.loc["rig.faults", "value"].count("sensor_spike") == 3
    table = _markdown_table(_departures(campaign))
    assert len(table.strip().splitlines()) == 2 + 2  # header, rule, one row per setting
