import re

import pandas as pd

from rtahs.report.document import _markdown_table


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
