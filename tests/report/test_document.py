import re

import pandas as pd

from rtahs.report.document import _markdown_table


def test_markdown_table_escapes_pipes_inside_cells():
    table = _markdown_table(pd.DataFrame({"quantity": ["max |delay| (ms)", "NRMS (%)"], "ours": [23.98, 0.345]}))
    rows = table.strip().splitlines()
    assert "max \\|delay\\| (ms)" in rows[2]
    cell_borders = [len(re.findall(r"(?<!\\)\|", row)) for row in rows]
    assert cell_borders == [3, 3, 3, 3]  # every row has the header's two cells
