"""The run directory object: it owns its lock and reads what the run records."""

import json

import pytest

from jaxja.config import preset
from jaxja.run import rundir
from jaxja.run.rundir import RunDir, RunDirError


def _written(tmp_path, **kw):
    run = RunDir(tmp_path / "run")
    run.prepare(resume=False, overwrite=False)
    config = preset("tiny", env="Meetup", method="ja")
    run.write(config, num_seeds=3, seed=5, **kw)
    return run, config


def test_a_written_run_reads_back_its_config_lanes_and_devices(tmp_path):
    run, config = _written(tmp_path, devices=3)
    assert run.started and run.config() == (config, 3, 5)
    assert run.rows() == [{"seed": 5}, {"seed": 6}, {"seed": 7}]
    assert run.devices() == 3 and run.layout() == (3, 1, 3)
    assert run.record() == {"config": json.loads(config.to_json()), "num_seeds": 3, "seed": 5,
                            "rows": None, "devices": 3}
    swept, _ = _written(tmp_path / "b", rows=[{"seed": 0, "lr": 0.1}, {"seed": 0, "lr": 0.2}])
    assert swept.rows() == [{"seed": 0, "lr": 0.1}, {"seed": 0, "lr": 0.2}]


def test_the_lock_is_held_until_released_and_a_second_holder_is_refused(tmp_path):
    run, _ = _written(tmp_path)
    run.lock()
    assert (run.path / rundir.LOCK).exists()
    with pytest.raises(RunDirError, match="is in use by process"):
        RunDir(run.path).prepare(resume=False, overwrite=True)
    run.release()
    run.release()  # a second release does nothing
    assert not (run.path / rundir.LOCK).exists()
    RunDir(run.path).prepare(resume=False, overwrite=True)  # free again: emptied
    assert not run.started


def test_a_layout_that_does_not_read_is_none_and_the_readers_name_the_file(tmp_path):
    run, _ = _written(tmp_path)
    (run.path / "run.json").write_text("{not json")
    assert run.layout() is None
    with pytest.raises(RunDirError, match="run.json is not valid JSON"):
        run.config()
    (run.path / "run.json").write_text(json.dumps({"num_seeds": 2, "seed": 0, "devices": 0}))
    assert run.layout() is None
    with pytest.raises(RunDirError, match="devices=0 must be an integer >= 1"):
        run.devices()
