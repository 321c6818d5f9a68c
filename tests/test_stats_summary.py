"""Summary statistics on synthetic episode tables with known answers (Table 2 columns)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gwtool.errors import GwtoolError
from gwtool.runs import EPISODE_COLUMNS, load_episodes, load_run, load_runs
from gwtool.stats import group_runs
from gwtool.stats.success import first_reaching, moving_success_rate
from gwtool.stats.summary import mean_sd, ordinal, summarise, to_csv, to_markdown


def write_run(folder: Path, success, steps=None, targets=None, model=None, seed=None, start=0) -> Path:
    """A run folder with episodes.csv (and config.yaml when model is given)."""
    n = len(success)
    steps = np.arange(1, n + 1) if steps is None else steps
    targets = ["main"] * n if targets is None else targets
    folder.mkdir(parents=True)
    lines = [",".join(EPISODE_COLUMNS)]
    for i in range(n):
        lines.append(f"{i + start},{targets[i]},{int(success[i])},{steps[i]},{steps[i] * 0.1:.6f},{steps[i] * 0.01:.6f},"
                     f"{-0.001 * steps[i]:.6f},{0.01 * (i % 7):.3f},{'goal' if success[i] else 'timeout'}")
    (folder / "episodes.csv").write_text("\n".join(lines) + "\n")
    if model is not None:
        (folder / "config.yaml").write_text(f"model: {model}\nseed: {seed}\nphantom: lad2d\n")
    return folder


def brute_force_first(success, window, thr):
    for i in range(window, len(success) + 1):
        if np.mean(success[i - window:i]) >= thr:
            return i
    return None


def test_milestones_of_constructed_sequence():
    # 50 failures then successes, one failure at episode 160: window (100) counts i - 50 successes
    # at episode i <= 149, so 95 % first at 145, 99 % at 149, 100 % at 150.
    s = np.array([0] * 50 + [1] * 250, bool)
    s[159] = False
    rate, w = moving_success_rate(s, 100)
    assert w == 100
    assert np.all(np.isnan(rate[:99])) and rate[99] == pytest.approx(0.5)
    assert first_reaching(rate, 0.95) == 145
    assert first_reaching(rate, 0.99) == 149
    assert first_reaching(rate, 1.0) == 150
    assert rate[159] == pytest.approx(0.99) and rate[258] == pytest.approx(0.99) and rate[259] == 1.0
    rng = np.random.default_rng(3)
    r = rng.random(400) < np.linspace(0.3, 1.0, 400)
    for thr in (0.9, 0.95, 0.99):
        assert first_reaching(moving_success_rate(r, 100)[0], thr) == brute_force_first(r, 100, thr)


def test_short_run_uses_whole_run_as_window():
    rate, w = moving_success_rate(np.array([1] * 19 + [0], bool), 100)
    assert w == 20 and np.isnan(rate[:19]).all() and rate[19] == pytest.approx(0.95)
    assert first_reaching(rate, 0.95) == 20 and first_reaching(rate, 0.99) is None


def test_per_target_window_runs_over_that_targets_episodes(tmp_path):
    # target a on even ordinals succeeds from its 11th episode; b always fails.
    n = 400
    targets = ["a" if i % 2 == 0 else "b" for i in range(n)]
    success = [(t == "a" and i // 2 >= 10) for i, t in enumerate(targets)]
    run = load_run(write_run(tmp_path / "r", success, targets=targets))
    rows = {r["target"]: r for r in summarise([run])}
    # a's 100-episode window holds k - 10 successes after its k-th episode -> 95 % at k = 105,
    # its 105th episode is run ordinal 2 * 105 - 1 = 209; 99 % at k = 109 -> ordinal 217.
    assert rows["a"]["ep95"] == 209 and rows["a"]["ep99"] == 217
    assert rows["b"]["ep95"] is None and rows["b"]["success_rate"] == 0.0
    assert rows["all"]["ep95"] is None and rows["all"]["success_rate"] == pytest.approx(190 / 400)
    assert rows["a"]["episodes"] == 200 and rows["a"]["window"] == 100


def test_window_means_and_sds(tmp_path):
    run = load_run(write_run(tmp_path / "r", [1] * 600))  # steps 1..600
    row = summarise([run])[0]
    sd100 = np.sqrt(100 * 101 / 12)  # sample sd of 100 consecutive integers
    assert row["steps_first100_mean"] == pytest.approx(50.5) and row["steps_first100_sd"] == pytest.approx(sd100)
    assert row["steps_last100_mean"] == pytest.approx(550.5) and row["steps_last100_sd"] == pytest.approx(sd100)
    assert row["steps_last500_mean"] == pytest.approx(350.5)
    assert row["steps_last500_sd"] == pytest.approx(np.sqrt(500 * 501 / 12))
    assert row["time_last100_mean"] == pytest.approx(55.05) and row["time_last500_n"] == 500
    assert row["reward_first100_mean"] == pytest.approx(-0.0505)
    assert row["max_wall_force_n"] == pytest.approx(0.06)
    assert mean_sd(np.array([2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]))[:2] == pytest.approx((5.0, np.sqrt(32 / 7)))
    assert np.isnan(mean_sd(np.array([3.0]))[1])


def test_short_run_windows_use_all_episodes(tmp_path):
    row = summarise([load_run(write_run(tmp_path / "r", [1] * 40))])[0]
    assert row["steps_last500_n"] == 40 and row["steps_last500_mean"] == pytest.approx(20.5)
    assert row["window"] == 40 and row["ep95"] == 40


def test_seeds_are_grouped_and_milestones_seed_averaged(tmp_path):
    a = write_run(tmp_path / "P2-seed0", [1] * 200, model="P2", seed=0)
    b = write_run(tmp_path / "P2-seed1", [0] * 10 + [1] * 190, model="P2", seed=1)
    c = write_run(tmp_path / "P1-x", [1] * 200, model="P1", seed=0)
    runs = load_runs([a, b, c])
    assert {k: [r.name for r in v] for k, v in group_runs(runs).items()} == {
        "P2": ["P2-seed0", "P2-seed1"], "P1": ["P1-x"]}
    rows = summarise(runs)
    group = next(r for r in rows if r["run"] == "all 2 seeds" and r["target"] == "all")
    # seed mean at episode i: (100 + min(100, i - 10)) / 200 -> 95 % at 100, 99 % at 108
    assert group["ep95"] == 100 and group["ep99"] == 108
    assert group["ep95_seeds"] == "100 105" and group["ep99_seeds"] == "100 109"
    assert group["steps_first100_n"] == 200 and group["steps_first100_mean"] == pytest.approx(50.5)
    assert group["seeds"] == 2 and group["model"] == "P2"
    assert sum(r["run"].startswith("all") for r in rows) == 2  # all + main target for P2 only


def test_markdown_and_csv_render_every_row(tmp_path):
    rows = summarise([load_run(write_run(tmp_path / "r", [0] * 50 + [1] * 150))])
    md = to_markdown(rows).splitlines()
    assert len(md) == 2 + len(rows) and "145th" in md[2] and "50.5 ± 29.0" in md[2]
    csv_lines = to_csv(rows).splitlines()
    assert len(csv_lines) == 1 + len(rows) and csv_lines[0].startswith("model,run,seeds,target")
    assert [ordinal(k) for k in (1, 2, 3, 11, 12, 13, 21, 101, 112, 201, 212, None)] == [
        "1st", "2nd", "3rd", "11th", "12th", "13th", "21st", "101st", "112th", "201st", "212th", "-"]


def test_bare_csv_and_episode_sorting(tmp_path):
    folder = tmp_path / "runA"
    write_run(folder, [1, 0, 1], start=1)
    text = (folder / "episodes.csv").read_text().splitlines()
    (tmp_path / "shuffled.csv").write_text("\n".join([text[0], text[3], text[1], text[2]]) + "\n")
    ep = load_episodes(tmp_path / "shuffled.csv")
    assert ep.episode.tolist() == [1, 2, 3] and ep.success.tolist() == [True, False, True]
    assert load_run(tmp_path / "shuffled.csv").model == "shuffled"
    assert load_run(folder / "episodes.csv").name == "runA"


@pytest.mark.parametrize("mutate, message", [
    (lambda t: t.replace("max_wall_force_n,", "").replace("total_reward", "reward"),
     "missing column(s) total_reward, max_wall_force_n"),
    (lambda t: t.replace("\n1,main,1,2,", "\n1,main,1,abc,"), "column 'steps' row 3: 'abc' is not a finite number"),
    (lambda t: t.replace("\n1,main,1,", "\n1,main,maybe,"), "column 'success' row 3"),
    (lambda t: t.replace("\n1,main,", "\n0,main,"), "episode 0 appears more than once"),
    (lambda t: t.splitlines()[0] + "\n", "episodes table has no rows"),
    (lambda t: "", "unreadable episodes table"),
    (lambda t: t + "9,main,1\n", "unreadable episodes table (row 5 has 3 fields, the header 9)"),
])
def test_bad_tables_name_the_file_and_problem(tmp_path, mutate, message):
    folder = write_run(tmp_path / "r", [1, 1, 1])
    csv = folder / "episodes.csv"
    csv.write_text(mutate(csv.read_text()))
    with pytest.raises(GwtoolError) as exc:
        load_run(folder)
    assert message in str(exc.value) and str(csv) in str(exc.value)


def test_missing_run_and_bad_config(tmp_path):
    with pytest.raises(GwtoolError, match="not found"):
        load_run(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(GwtoolError, match="no episodes.csv"):
        load_run(tmp_path / "empty")
    folder = write_run(tmp_path / "r", [1])
    (folder / "config.yaml").write_text("model: [unclosed\n")
    with pytest.raises(GwtoolError, match="config.yaml: line 2: not valid YAML"):
        load_run(folder)
    (folder / "config.yaml").write_text("- a list\n")
    with pytest.raises(GwtoolError, match="run config must be a mapping"):
        load_run(folder)


def test_markdown_flags_milestones_from_short_windows(tmp_path):
    targets = ["rare" if i % 25 == 0 else "main" for i in range(200)]
    rows = summarise([load_run(write_run(tmp_path / "r", [1] * 200, targets=targets))])
    rare = next(r for r in rows if r["target"] == "rare")
    assert rare["window"] == 8 and rare["ep95"] == 176  # 8 rare episodes: window 8, full at ordinal 176
    line = next(l for l in to_markdown(rows).splitlines() if "| rare |" in l)
    assert "| 176th (w=8) | 176th (w=8) |" in line
    assert "(w=" not in next(l for l in to_markdown(rows).splitlines() if "| all |" in l)
