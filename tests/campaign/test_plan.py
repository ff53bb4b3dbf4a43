import pytest
import yaml

from rtahs.campaign.errors import CampaignError
from rtahs.campaign.plan import load_campaign, plan_runs, resolved_document


@pytest.fixture
def plan(write_campaign):
    return lambda text, sets=(): plan_runs(load_campaign(write_campaign(text), sets=sets))


@pytest.fixture
def error_of(plan):
    def error(text, sets=()) -> str:
        with pytest.raises(CampaignError) as caught:
            plan(text, sets)
        message = str(caught.value)
        assert "\n" not in message
        return message

    return error


def test_runs_with_equal_configs_share_one_object_and_keep_their_values(plan):
    """A 10,000-run plan holds one copy of each distinct rig and controller config (they are frozen)."""
    runs = plan("""\
        name: g
        steps:
          - name: s
            procedure: fake
            grid:
              product: {mass_kg: [10, 20, 30], rig.motor.stroke_mm: [30.0, 35.0]}
            replicates: 2
    """)
    assert len({id(r.rig) for r in runs}) == 2 and len({id(r.controller) for r in runs}) == 1
    assert all(r.rig.motor.stroke_mm == r.grid["rig.motor.stroke_mm"] for r in runs)
    assert len({r.run_id for r in runs}) == len(runs) == 12


def test_product_then_zip_expansion(plan):
    runs = plan("""\
        name: g
        steps:
          - name: s
            procedure: fake
            grid:
              product: {mass_kg: [10, 20], params.damping_pct: [1, 2, 3]}
              zip: {frequency_hz: [2.0, 3.0], rig.motor.stroke_mm: [30.0, 35.0]}
    """)
    assert len(runs) == 2 * 3 * 2
    assert [r.index for r in runs] == list(range(12))
    first, last = runs[0], runs[-1]
    assert first.grid == {"params.mass_kg": 10, "params.damping_pct": 1, "params.frequency_hz": 2.0, "rig.motor.stroke_mm": 30.0}
    assert runs[1].grid["params.frequency_hz"] == 3.0 and runs[1].rig.motor.stroke_mm == 35.0
    assert runs[2].grid["params.damping_pct"] == 2
    assert (last.params.mass_kg, last.params.damping_pct, last.params.frequency_hz) == (20.0, 3.0, 3.0)
    assert len({r.run_id for r in runs}) == 12


def test_resolution_order(plan, basic):
    free, *_ = plan(basic)
    assert free.rig.motor.stroke_mm == 35.0  # campaign rig
    assert free.params.frequency_hz == 2.0  # step params over the kind default
    assert free.params.duration_s == 0.4  # procedures/fake.yaml
    assert free.params.damping_pct == 1.0  # the kind's default
    override = plan(basic.replace("        params:\n", "        rig: {motor: {stroke_mm: 30.0}}\n        params:\n"))
    assert override[0].rig.motor.stroke_mm == 30.0  # step rig over campaign rig
    assert [r.rig.load_cell.noise_n for r in override[:2]] == [0.02, 0.01]  # grid rig.*


def test_run_ids_are_stable_and_local(plan, basic):
    runs = plan(basic)
    assert [r.run_id for r in plan(basic)] == [r.run_id for r in runs]
    assert all(len(r.run_id) == 16 and int(r.run_id, 16) >= 0 for r in runs)
    changed = plan(basic.replace("[10.0, 20.0]", "[10.0, 25.0]"))
    differ = [a.index for a, b in zip(runs, changed, strict=True) if a.run_id != b.run_id]
    assert differ == [2, 3]  # only the runs with mass 20 -> 25
    assert [r.seed for r in changed[:2]] == [r.seed for r in runs[:2]]


def test_replicates_differ_in_seed_and_id(plan):
    runs = plan("""\
        name: r
        seed: 3
        steps:
          - {name: s, procedure: fake, replicates: 3}
    """)
    assert [r.params.replicate for r in runs] == [0, 1, 2]
    assert [r.grid for r in runs] == [{"params.replicate": k} for k in range(3)]
    assert len({r.seed for r in runs}) == 3 and len({r.run_id for r in runs}) == 3
    assert all(0 <= r.seed < 2**32 for r in runs)


def test_resolved_document_of_replicates_replans_to_the_same_runs(plan, write_campaign):
    campaign = load_campaign(write_campaign("""\
        name: r
        steps:
          - {name: s, procedure: fake, replicates: 3}
    """))
    resolved = resolved_document(campaign)
    assert "replicate" not in resolved["steps"][0]["params"]  # the replicates' (schema: set in one place)
    again = plan(yaml.safe_dump(resolved, sort_keys=False))
    assert [r.run_id for r in again] == [r.run_id for r in plan_runs(campaign)]


def test_resolved_document_replans_to_the_same_runs(plan, write_campaign, basic):
    campaign = load_campaign(write_campaign(basic))
    resolved = resolved_document(campaign)
    assert resolved["rig"]["motor"]["stroke_mm"] == 35.0 and resolved["rig"]["load_cell"]["noise_n"] == 0.02  # every default
    assert resolved["steps"][0]["rig"] == {} and resolved["steps"][0]["controller"] == {}  # the step changes nothing itself
    assert resolved["steps"][0]["params"]["duration_s"] == 0.4
    assert resolved["steps"][0]["grid"]["product"] == {"params.mass_kg": [10.0, 20.0], "rig.load_cell.noise_n": [0.02, 0.01]}
    assert "mass_kg" not in resolved["steps"][0]["params"]  # the grid's
    text = yaml.safe_dump(resolved, sort_keys=False)
    assert [r.run_id for r in plan(text)] == [r.run_id for r in plan_runs(campaign)]
    slower = plan(text, sets=["rig.motor.transport_delay_ms=20"])  # a --set on the stored campaign reaches every step
    assert {r.rig.motor.transport_delay_ms for r in slower} == {20.0}


@pytest.mark.parametrize("replace, expected", [
    (("stroke_mm: 35.0", "stroke_mm: -35.0"), "campaigns/test.yaml:5: rig.motor.stroke_mm = -35.0: must be > 0"),
    (("stroke_mm: 35.0", "stroke_mm: thirty"), "rig.motor.stroke_mm = 'thirty': expected a number, got a string"),
    (("stroke_mm: 35.0", "strok_mm: 35.0"), "campaigns/test.yaml:5: rig.motor.strok_mm: unknown field; allowed: transport_delay_ms,"),
    (("frequency_hz: 2.0", "frequncy_hz: 2.0"), ":10: steps.0.params.frequncy_hz: unknown field; allowed: mass_kg, frequency_hz,"),
    (("frequency_hz: 2.0", "frequency_hz: 400.0"), ":10: steps.0.params.frequency_hz = 400.0: dt/T_n must be < 1/pi"),
    (("frequency_hz: 2.0", "initial_mm: 50"), ":10: steps.0.params.initial_mm = 50.0: must be inside the stroke (< 35.0 mm)"),
    (("[10.0, 20.0]", "[10.0, -1.0]"), ":13: steps.0.grid.product.mass_kg.1 = -1.0: must be > 0"),
    (("[0.02, 0.01]", "[0.02, -1]"), ":14: steps.0.grid.product.rig.load_cell.noise_n.1 = -1: must be >= 0"),
    (("[0.02, 0.01]", "[]"), ":14: steps.0.grid.product.rig.load_cell.noise_n = []: must not be empty"),
    (("[0.02, 0.01]", "[0.02, 0.01]\n            rig.tunnel.wind_speed_m_s: [99]"), ":15: steps.0.grid.product.rig.tunnel.wind_speed_m_s.0 = 99: must be <= 23"),
    (("procedure: plain", "procedure: nope"), ":16: steps.1.procedure = 'nope': no procedures/nope.yaml; allowed: fake, plain"),
    (("name: other", "name: free"), ":15: steps.1.name = 'free': duplicate step name (step 0 has it)"),
    (("seed: 7", "seed: 7.5"), ":2: seed = 7.5: expected an integer, got a number"),
    (("name: basic", "name: Basic Campaign"), ":1: name = 'Basic Campaign': must match"),
    (("procedure: plain", "procedure: plain\n        replicates: 2"), ":17: steps.1.replicates = 2: procedure kind 'plain' has no 'replicate' parameter"),
    (("procedure: plain", "procedure: plain\n        grid: {zip: {mass_kg: [1, 2], damping_pct: [1]}}"),
     ":17: steps.1.grid.zip.damping_pct: has 1 values; zipped lists must have equal lengths (mass_kg has 2)"),
    (("procedure: plain", "procedure: plain\n        grid: {product: {mass_kg: [1]}, zip: {params.mass_kg: [2]}}"),
     "steps.1.grid.zip.params.mass_kg: varies params.mass_kg again (already varied by product.mass_kg)"),
    (("procedure: plain", "procedure: plain\n        grid: {product: {mass_kg: [1, 1]}}"), ":15: steps.1 = 'other': run 1 has the same inputs as run 0"),
])
def test_errors_name_the_line_that_supplied_the_value(error_of, basic, replace, expected):
    assert expected in error_of(basic.replace(*replace))


def test_error_in_a_procedure_default_names_the_procedure_file(project, error_of, basic):
    (project / "procedures" / "fake.yaml").write_text("procedure: fake\nparams:\n  duration_s: -1\n")
    assert error_of(basic).startswith("procedures/fake.yaml:3: params.duration_s = -1: must be > 0")
    (project / "procedures" / "fake.yaml").write_text("procedure: nonesuch\n")
    assert error_of(basic).startswith("procedures/fake.yaml:1: procedure = 'nonesuch': unknown procedure kind; allowed:")


def test_procedures_dir_beside_the_campaign_wins(project, write_campaign, basic, tmp_path_factory, monkeypatch):
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    monkeypatch.chdir(elsewhere)
    runs = plan_runs(load_campaign(project / "campaigns" / write_campaign(basic).name))
    assert runs[0].params.duration_s == 0.4
