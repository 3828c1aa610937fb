"""``ca3p-bench-compare``: ratios against the first folder, repeated runs pooled per trial, same plans counted."""

import json

from ca3p_planner.bench_compare import compare, load_runs, main


def _write(folder, times, nodes, lengths):
    folder.mkdir()
    trials = [{"scene": "paper_scene1", "planner": "ca3p", "trial": i, "seed": 1 + i, "success": True,
               "planned": True, "planning_time_s": t, "nodes": n, "path_length_m": length}
              for i, (t, n, length) in enumerate(zip(times, nodes, lengths))]
    (folder / "results.json").write_text(json.dumps({"trials": trials}))
    return str(folder)


def test_ratios_pooling_and_same_plans(tmp_path, capsys):
    old = _write(tmp_path / "old", [4.0, 2.0, 6.0], [400, 200, 600], [0.5, 0.6, 0.7])
    new1 = _write(tmp_path / "new1", [0.4, 0.3, 0.5], [400, 200, 601], [0.5, 0.6, 0.7])
    new2 = _write(tmp_path / "new2", [0.6, 0.1, 0.7], [400, 200, 601], [0.5, 0.6, 0.7])
    rows = compare(load_runs([f"old={old}", f"new={new1}", f"new={new2}"]))
    ref, new = rows
    assert ref["ratio"] == 1.0 and ref["same_plans"] == 3
    # per-trial medians over the two runs: 0.5, 0.2, 0.6 -> median 0.5; reference median 4.0
    assert new["runs"] == 2 and abs(new["median_s"] - 0.5) < 1e-12 and abs(new["ratio"] - 8.0) < 1e-12
    assert new["same_plans"] == 2  # the third trial grew a different tree
    assert abs(new["median_ms_per_node"] - 1.0) < 1e-12  # 0.5 s / 400, 0.2 / 200, 0.6 / 601 -> median 1.0 ms
    assert main([f"old={old}", f"new={new1}"]) == 0
    assert "| paper_scene1 | ca3p | new | 3/3 |" in capsys.readouterr().out


def test_a_spec_without_a_label_is_refused(tmp_path, capsys):
    assert main([str(tmp_path)]) == 2
    assert "LABEL=DIR" in capsys.readouterr().err


def test_group_pools_scenes_by_the_part_of_their_name_the_pattern_matches(tmp_path):
    folder = tmp_path / "r"
    folder.mkdir()
    trials = [{"scene": f"/x/random_b{k:02d}_f0.00_s{s:04d}.json", "planner": "ca3p", "trial": 0, "seed": 1,
               "success": True, "planned": True, "planning_time_s": 0.1 * k, "nodes": 100, "path_length_m": 0.5}
              for k in (3, 12) for s in (1, 2)]
    (folder / "results.json").write_text(json.dumps({"trials": trials}))
    rows = compare(load_runs([f"a={folder}"], group=r"random_b\d+"))
    assert [(r["scene"], r["trials"]) for r in rows] == [("random_b03", 2), ("random_b12", 2)]
    assert rows[1]["median_ms_per_node"] > rows[0]["median_ms_per_node"]
