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


def test_a_thesis_table_keeps_its_shape_and_each_cell_has_ours_the_thesiss_the_difference_and_a_verdict():
    from rtahs.procedures.comparison import at_most_row, frame, value_row
    from rtahs.report.parts import thesis_tables

    rows = [value_row("Table 4.1: ζ_m (%)", inputs, f"ζ_t {zeta:g} %", f"{f:g} Hz, {m:g} kg", zeta + 0.05, zeta + 0.04, 0.05)
            for inputs in ("", ) for zeta in (0.2, 0.4) for f in (3.0, 4.0) for m in (60.0, 15.0)]
    rows.append(at_most_row("Fig 3.6 (a)", "transport_delay_ms 30", "max |delay| (ms)", "improved_aic", 2.6, 1.0))
    tables = dict(thesis_tables(frame(rows)))
    md, _ = tables["Table 4.1: ζ_m (%)"]
    lines = md.strip().splitlines()
    assert lines[0] == "|  | 3 Hz, 60 kg | 3 Hz, 15 kg | 4 Hz, 60 kg | 4 Hz, 15 kg |"
    assert len(lines) == 2 + 2  # one row per target damping
    assert lines[2].startswith("| ζ_t 0.2 % | 0.25 / 0.24 / +0.01 pass |")
    delay_md, delay_html = tables["Fig 3.6 (a)"]
    assert "| transport_delay_ms 30: max \\|delay\\| (ms) | 2.6 / ≤ 1 / fail |" in delay_md  # a bound, as a bound
    assert 'class="fail"' in delay_html and "thesis ≤ 1" in delay_html
