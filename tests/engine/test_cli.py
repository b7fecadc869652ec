"""`doorway` as a user types it (in-process, with the toy flow and test plugins)."""

import json
import os

import pytest

import toyplugins
from engine.cli import main

TOY_CONF = os.path.join(os.path.dirname(__file__), "toy", "toyconf")


@pytest.fixture(autouse=True)
def _plugins():
    toyplugins.register()


def run(tmp_path, *overrides, multirun=False):
    args = ["run", f"hydra.searchpath=[file://{TOY_CONF}]", "flow=toy", "inpainter=mean_fill_test",
            "--quiet", *overrides]
    if multirun:
        args += ["-m", f"hydra.sweep.dir={tmp_path}/multi"]
    else:
        args += [f"hydra.run.dir={tmp_path}/run"]
    return main(args)


def test_run_writes_the_run_directory(tmp_path):
    assert run(tmp_path) == 0
    out = tmp_path / "run"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "ok" and metrics["metrics"]["views"] == 3.0
    assert set(metrics["steps"]) == {"views", "inpaint", "score"}
    assert all(s["status"] == "ran" for s in metrics["steps"].values())
    assert "inpainter:" in (out / "config.yaml").read_text()
    from engine.record import summarize

    s = summarize(str(out / "run.mcap"))
    assert s["complete"] and s["topics"]["/inpaint/0/image"]["schema"] == "foxglove.CompressedImage"
    assert "config" in s["metadata"] and s["metadata"]["run"]["flow"] == "toy"


def test_second_run_is_served_from_the_cache(tmp_path):
    assert run(tmp_path) == 0
    calls = toyplugins.CALLS["inpaint"]
    assert run(tmp_path / "again") == 0
    assert toyplugins.CALLS["inpaint"] == calls
    steps = json.loads((tmp_path / "again" / "run" / "metrics.json").read_text())["steps"]
    assert steps["score"]["status"] == "cached"
    from engine.record import summarize

    topics = summarize(str(tmp_path / "again" / "run" / "run.mcap"))["topics"]
    assert topics["/inpaint/2/image"]["count"] == 1  # cached outputs are recorded too


def test_plugin_typo_gets_did_you_mean(tmp_path, capsys):
    assert main(["run", f"hydra.searchpath=[file://{TOY_CONF}]", "flow=toy", "inpainter=mean_fil_test"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "no inpainter plugin or preset named 'mean_fil_test'; did you mean 'mean_fill_test'?" in err[0]
    assert "available:" in err[0]


def test_unknown_key_and_wrong_type_are_one_line(tmp_path, capsys):
    assert run(tmp_path, "inpainter.levle=0.2") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown config key 'inpainter.levle'" in err[0]
    assert run(tmp_path, "inpainter.level=bright") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "inpainter.level" in err[0] and "bright" in err[0]


def test_a_sweep_without_m_is_refused(tmp_path, capsys):
    assert run(tmp_path, "toy.gain=1,2") == 2
    assert "add -m" in capsys.readouterr().err


def test_a_failing_step_reports_one_line_and_keeps_results(tmp_path, capsys):
    assert run(tmp_path, "toy.fail_on=1") == 1
    err = capsys.readouterr().err
    assert "step 'inpaint[1]' failed: view 1 is configured to fail" in err
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["status"] == "failed" and metrics["steps"]["views"]["status"] == "ran"


def test_bad_input_in_a_step(tmp_path, capsys):
    assert run(tmp_path, "toy.views=0") == 1
    assert "toy.views must be >= 1" in capsys.readouterr().err


def test_multirun_basic_launcher_reuses_upstream(tmp_path):
    assert run(tmp_path, "toy.gain=1.0,2.0", multirun=True) == 0
    jobs = sorted((tmp_path / "multi").glob("[0-9]*/metrics.json"))
    results = [json.loads(p.read_text()) for p in jobs]
    assert len(results) == 2
    assert results[1]["metrics"]["mask_mae"] == pytest.approx(2 * results[0]["metrics"]["mask_mae"])
    assert results[1]["steps"]["inpaint"]["status"] in ("cached", "unused")


def test_plugins_list_and_show(capsys):
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert "mean_fill_test" in out and "inpainter" in out
    assert main(["plugins", "show", "mean_fill_test"]) == 0
    out = capsys.readouterr().out
    assert "level" in out and "0.5" in out and "Grey level written into the mask" in out
    assert main(["plugins", "show", "mean_fil_test"]) == 2
    assert "did you mean 'mean_fill_test'" in capsys.readouterr().err


def test_plugins_show_describes_a_flows_own_settings_sections(capsys):
    """A name no plugin has: the flow section of that dotted name, with types and ranges."""
    assert main(["plugins", "show", "panofloor.tour.stereo"]) == 0
    out = capsys.readouterr().out
    assert "settings of flow panofloor" in out and "ipd" in out and "(0, inf)" in out
    assert main(["plugins", "show", "anchoring"]) == 0
    out = capsys.readouterr().out
    assert "baselines, transition" in out and "max_iterations" in out and "[1, inf)" in out
    assert main(["plugins", "show", "panofloor.tour.sterep"]) == 2
    err = capsys.readouterr().err
    assert "no plugin or flow section named 'panofloor.tour.sterep'" in err and "anchoring" in err


def test_inspect(tmp_path, capsys):
    assert run(tmp_path) == 0
    capsys.readouterr()
    assert main(["inspect", str(tmp_path / "run")]) == 0
    out = capsys.readouterr().out
    assert "/inpaint/0/image" in out and "mask_mae" in out
    assert main(["inspect", str(tmp_path / "missing.mcap")]) == 2
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file")
    capsys.readouterr()
    assert main(["inspect", str(tmp_path / "junk.mcap")]) == 2
    assert "not an MCAP file" in capsys.readouterr().err


def test_help_and_unknown_command(capsys):
    assert main(["--help"]) == 0
    assert "doorway run" in capsys.readouterr().out
    assert main(["rnu"]) == 2
    assert "did you mean 'run'" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["joblib", "submitit_local"])
def test_multirun_with_parallel_launchers(tmp_path, monkeypatch, launcher):
    pytest.importorskip("hydra_plugins.hydra_joblib_launcher" if launcher == "joblib"
                        else "hydra_plugins.hydra_submitit_launcher")
    toy = os.path.dirname(TOY_CONF)  # workers are new processes: they import the toy flow by path
    monkeypatch.setenv("PYTHONPATH", toy + os.pathsep + os.environ.get("PYTHONPATH", ""))
    extra = ["hydra.launcher.n_jobs=2"] if launcher == "joblib" else ["hydra.launcher.timeout_min=5"]
    assert run(tmp_path, f"hydra/launcher={launcher}", *extra, "toy.gain=1.0,3.0", multirun=True) == 0
    results = [json.loads(p.read_text()) for p in sorted((tmp_path / "multi").glob("[0-9]*/metrics.json"))]
    assert len(results) == 2 and all(r["status"] == "ok" for r in results)
    assert results[1]["metrics"]["mask_mae"] == pytest.approx(3 * results[0]["metrics"]["mask_mae"])


def test_bench_engine_smoke(capsys, tmp_path, monkeypatch):
    import flows.bench as bench

    monkeypatch.setattr(bench, "DOCS", str(tmp_path / "benchmarks.md"))
    assert main(["bench", "engine", "--quick", "--no-prefect"]) == 0
    out = capsys.readouterr().out
    for row in ("local executor overhead", "cache hit", "record a 640x480 image"):
        assert row in out
    assert not (tmp_path / "benchmarks.md").exists()  # printing only unless --record
    assert main(["bench", "engine", "--quick", "--no-prefect", "--record"]) == 0
    doc = (tmp_path / "benchmarks.md").read_text()
    assert "<!-- bench:engine -->" in doc and "doorway bench engine --no-prefect" in doc
    assert main(["bench", "engien"]) == 2
    assert "did you mean 'engine'" in capsys.readouterr().err


def test_plain_flow_settings_are_typed_by_their_defaults(tmp_path, capsys):
    assert run(tmp_path, "toy.gain=loud") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: toy.gain expects a number (default 1.0), got 'loud'"]
    assert run(tmp_path, "toy.gain=2") == 0  # an int where a float is expected is fine


def test_a_value_of_the_wrong_type_is_one_line_naming_the_override_and_the_type(capsys):
    assert main(["run", "flow=panofloor", "segmenter.corner_cut_px=abc"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "bad value in 'segmenter.corner_cut_px=abc'" in err and "Float" in err


def test_a_stage_of_another_flow_names_that_flow(capsys):
    assert main(["run", "segmenter=classical"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "flow transition (the default) has no 'segmenter' stage; it belongs to flow=panofloor" in err
    assert main(["run", "flow=panofloor", "inpainter.radius=3"]) == 2
    assert "flow panofloor has no 'inpainter' stage; it belongs to flow=transition" in \
        capsys.readouterr().err


def test_a_misspelt_config_key_gets_the_closest_neighbouring_key(capsys):
    assert main(["run", "anchoring.blendin=false"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "unknown config key 'anchoring.blendin'; did you mean 'blending'?" in err
    assert "+anchoring.blendin" not in err  # no advice to add the typo as a new key
    # a misspelt segment inside the key: the hint is for that segment
    assert main(["run", "flow=panofloor", "panofloor.homez.split=test"]) == 2
    assert "unknown config key 'panofloor.homez.split'; did you mean 'homes'?" in capsys.readouterr().err


def test_a_key_added_with_plus_must_exist_in_its_section(capsys):
    """`+key=value` gets past Hydra's struct check; the schema check refuses a key the
    section's settings or the plugin's config lack, and keeps those it has."""
    assert main(["run", "+anchoring.frams=8"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "unknown config key 'anchoring.frams'; did you mean 'frames'?" in err
    assert main(["run", "+localizer.ratio_tset=0.7"]) == 2
    assert "unknown config key 'localizer.ratio_tset'" in capsys.readouterr().err
    assert main(["run", "flow=panofloor", "+pano_depth.photos_settings.colums=256"]) == 2
    assert "unknown config key 'pano_depth.photos_settings.colums'; did you mean 'columns'?" in \
        capsys.readouterr().err
    assert main(["run", "flow=panofloor", "+pano_depth.photos_settings.columns=256",
                 "--cfg", "job"]) == 0  # a real setting of the plugin it names


def test_a_key_in_the_wrong_section_is_pointed_to_where_it_lives(capsys):
    """A setting given under another section (the stage settings that moved out of
    `panofloor.openings` and `panofloor.tour`) names the key the config does have."""
    assert main(["run", "flow=panofloor", "panofloor.openings.doors_from_labels=true"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert ("unknown config key 'panofloor.openings.doors_from_labels'; the config has "
            "'openings.doors_from_labels'") in err
    assert main(["run", "flow=panofloor", "panofloor.tour.room_links=3"]) == 2
    assert "the config has 'graph_builder.room_links'" in capsys.readouterr().err
