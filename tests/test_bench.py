"""``make bench``'s arithmetic (never its timings: machines here are noisy): the machine's load from
``/proc/stat``, the median of quiet trials, and the issue's figures against their targets."""

import pytest

from rtahs import bench


def test_busy_seconds_count_everything_but_idle_and_iowait():
    line = "cpu  100 20 30 5000 400 6 7 8 90 0"  # user nice system idle iowait irq softirq steal guest guest_nice
    assert bench.busy_s(line, 100.0) == pytest.approx((100 + 20 + 30 + 6 + 7 + 8) / 100.0)  # guest is inside user


def test_machine_load_subtracts_this_process():
    with bench.machine_load() as load:
        sum(i * i for i in range(2_000_000))  # busy here: counted as the trial's own CPU, not as others' load
    assert load["wall_s"] > 0 and load["cpu_s"] > 0
    assert load["other_load_cores"] >= 0.0


def trial(wall_s, load):
    return {"wall_s": wall_s, "other_load_cores": load}


def test_quiet_median_drops_loaded_trials():
    quiet = bench.QUIET_LOAD_CORES
    result = bench.quiet_median([trial(1.0, 0.0), trial(9.0, quiet + 0.5), trial(3.0, quiet), trial(2.0, 0.1)])
    assert result["wall_s"] == 2.0  # of 1, 3, 2: the loaded 9 s trial is dropped
    assert (result["quiet"], result["quiet_trials"], result["dropped_trials"]) == (True, 3, 1)
    assert result["wall_s_trials"] == [1.0, 9.0, 3.0, 2.0]


def test_no_quiet_trial_gives_every_trials_median_flagged():
    result = bench.quiet_median([trial(1.0, 2.0), trial(5.0, 2.0), trial(3.0, 2.0)])
    assert (result["wall_s"], result["quiet"], result["dropped_trials"]) == (3.0, False, 3)


def campaign(wall1, wall2, runs, quiet=True):
    return {"jobs1": {"wall_s": wall1, "runs": runs, "run_ms_median": 9.0, "ticks_median_run": 31250.0, "quiet": quiet,
                      "simulated_s": runs * 62.5},
            "jobs2": {"wall_s": wall2, "runs": runs, "simulated_s": runs * 62.5, "quiet": quiet},
            "speedup_jobs2_over_jobs1": wall1 / wall2}


def test_headline_figures_and_targets():
    report = {"campaign_cli": campaign(3.0, 2.5, 108), "campaign_large": campaign(6.24, 3.6, 324, quiet=False),
              "campaign_dask": {"skipped": "not available"}, "compiled_loop": {"ns_per_tick": 192.0}}
    figures = bench.headline(report)
    per_run = figures["per_run_beyond_loop_ms"]
    assert per_run["value"] == pytest.approx(1e3 * (6.24 - 3.0) / 216 - 6.0)  # 15 ms a run, less its loop: 192 ns x 31250 ticks
    assert per_run["inside_a_run_ms"] == pytest.approx(9.0 - 6.0)
    assert per_run["in_compiled_loops"] == pytest.approx((1e3 * (6.24 - 3.0) / 216 - 6.0) / 6.0)
    assert (per_run["met"], per_run["quiet"]) == (True, False)
    assert figures["campaign108_jobs2_realtime_ratio"]["value"] == pytest.approx(108 * 62.5 / 2.5)
    assert figures["campaign108_jobs2_realtime_ratio"]["met"]
    assert figures["campaign324_speedup_jobs2_over_jobs1"]["met"] is True  # 6.24 / 3.6 = 1.73
    assert figures["dask_overhead_over_jobs2"] == {"skipped": "not available"}
    assert "help_wall_s" not in figures  # its section was not measured
