"""doie.train and doie.presets: the CLI's files, errors, threads and Ctrl-C."""

import os
import signal
import threading

import pytest

import doie
from conftest import read_csv, run_cli

# A tiny run: a few episodes of a small network, updates from the second episode.
TINY = {
    "run.checkpoint_every": 2,
    "run.updates_per_episode": 4,
    "run.eval_episodes": 1,
    "agent.hidden": 16,
    "replay.batch_size": 16,
}


def cli_set(settings):
    out = []
    for k, v in settings.items():
        out += ["--set", f"{k}={v}"]
    return out


def untimed(path):
    """metrics.csv without its `[s]` (seconds) columns."""
    rows = read_csv(path)
    keep = [i for i, name in enumerate(rows[0]) if not name.endswith("[s]")]
    return [[r[i] for i in keep] for r in rows]


def test_train_writes_the_files_of_the_cli(doie_bin, tmp_path):
    doie.train("pointmaze", "doie", 2, out=tmp_path / "py", settings=TINY, episodes=5, progress=False)
    run_cli(doie_bin, "train", "--task", "pointmaze", "--method", "doie", "--seed", 2, "--episodes", 5,
            "--out", tmp_path / "cli", "--quiet", *cli_set(TINY))
    a = tmp_path / "py" / "pointmaze" / "doie" / "seed2"
    b = tmp_path / "cli" / "pointmaze" / "doie" / "seed2"
    assert untimed(a / "metrics.csv") == untimed(b / "metrics.csv")
    assert len(untimed(a / "metrics.csv")) == 6
    for name in ["visited.csv", "covering_set.csv", "knownness.json", "checkpoint.bin", "config.toml"]:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_callback_sees_every_episode_and_summary(tmp_path):
    rows = []
    r = doie.train("mountaincar", "doie", 0, out=tmp_path, settings={**TINY, "env.max_episode_steps": 30},
                   episodes=3, callback=rows.append)
    assert [row["episode"] for row in rows] == [1, 2, 3]
    assert rows[-1]["episodes"] == 3 and rows[-1]["env_steps"] == 90
    assert r.summary["episodes"] == 3 and r.path == tmp_path / "mountaincar" / "doie" / "seed0"


def test_presets_and_bad_settings():
    p = doie.presets("pointmaze", "doie")
    assert p["run.task"] == "pointmaze" and p["env.max_episode_steps"] == 50
    # Looked up by its last part: the key may move into a method's section.
    d0 = [v for k, v in doie.presets("pointmaze", "doie", {"explore.doie.d0": 0.25}).items() if k.endswith(".d0")]
    assert d0 == [0.25]
    with pytest.raises(ValueError, match=r"unknown setting 'run.episode' \(did you mean 'run.episodes'\?\)"):
        doie.presets("pointmaze", "doie", {"run.episode": 3})
    with pytest.raises(ValueError, match="run.episodes"):
        doie.train("pointmaze", "doie", 0, settings={"run.episodes": -1}, progress=False)
    with pytest.raises(TypeError, match="mapping"):
        doie.presets("pointmaze", "doie", [("explore.doie.d0", 1)])
    with pytest.raises(TypeError, match="not a setting value"):
        doie.presets("pointmaze", "doie", {"explore.doie.d0": object()})


def test_old_key_names_warn_with_the_new_name():
    with pytest.warns(FutureWarning, match="'agent.batch_size' is now 'replay.batch_size'"):
        p = doie.presets("pointmaze", "doie", {"agent.batch_size": 32})
    assert p["replay.batch_size"] == 32
    with pytest.warns(FutureWarning, match="is now 'replay.batch_size'"):
        doie.Knownness("pointmaze", settings={"agent.batch_size": 32})
    # The flat [explore] names of before the per-method sections.
    with pytest.warns(FutureWarning, match="'explore.d0' is now 'explore.doie.d0'"):
        p = doie.presets("pointmaze", "doie", {"explore.d0": 0.3})
    assert p["explore.doie.d0"] == 0.3


def test_another_thread_runs_while_training(tmp_path):
    # The callback is a builtin (list.append), so no Python code runs inside the run:
    # the watcher can see a count strictly between 0 and the end only if the run lets
    # go of the GIL while it works.
    rows = []
    seen = set()
    stop = threading.Event()

    def watch():
        while not stop.is_set():
            seen.add(len(rows))

    t = threading.Thread(target=watch)
    t.start()
    try:
        doie.train("pointmaze", "doie", 0, out=tmp_path, settings=TINY, episodes=30, callback=rows.append)
    finally:
        stop.set()
        t.join()
    assert len(rows) == 30
    during = sorted(n for n in seen if 0 < n < 30)
    assert during, f"the other thread never ran while the run worked (it saw {sorted(seen)})"


def test_keyboard_interrupt_stops_at_an_episode_end_with_a_checkpoint(doie_bin, tmp_path):
    # SIGINT comes from another thread after episode 2, while the run works; later
    # callbacks wait until it is sent, so the run cannot end first. The run stops at the
    # end of an episode, checkpointed, and the CLI finishes it as an uninterrupted run.
    sent = threading.Event()

    def kill():
        os.kill(os.getpid(), signal.SIGINT)
        sent.set()

    def cb(row):
        if row["episode"] == 2:
            threading.Thread(target=kill).start()
        elif row["episode"] > 2:
            sent.wait()

    # Python leaves SIGINT ignored when it starts with it ignored (a background job).
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            doie.train("pointmaze", "doie", 1, out=tmp_path / "a", settings=TINY, episodes=40, callback=cb)
    finally:
        signal.signal(signal.SIGINT, old)
    run = tmp_path / "a" / "pointmaze" / "doie" / "seed1"
    assert (run / "checkpoint.bin").is_file()
    done = len(read_csv(run / "metrics.csv")) - 1
    assert 2 <= done < 40
    run_cli(doie_bin, "train", "--resume", run, "--quiet")
    doie.train("pointmaze", "doie", 1, out=tmp_path / "b", settings=TINY, episodes=40, progress=False)
    b = tmp_path / "b" / "pointmaze" / "doie" / "seed1"
    assert untimed(run / "metrics.csv") == untimed(b / "metrics.csv")
    assert (run / "checkpoint.bin").read_bytes() == (b / "checkpoint.bin").read_bytes()
    # A later run in the same process is not stopped by the old request.
    r = doie.train("pointmaze", "doie", 5, out=tmp_path / "c", settings=TINY, episodes=3, progress=False)
    assert r.summary["episodes"] == 3


def test_a_callback_error_stops_the_run_with_a_checkpoint(tmp_path):
    def cb(row):
        if row["episode"] == 3:
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        doie.train("pointmaze", "doie", 0, out=tmp_path, settings=TINY, episodes=10, callback=cb)
    run = tmp_path / "pointmaze" / "doie" / "seed0"
    assert (run / "checkpoint.bin").is_file()
    assert len(read_csv(run / "metrics.csv")) - 1 == 3


def test_without_a_callback_a_tqdm_bar_shows_progress(tmp_path, capsys):
    pytest.importorskip("tqdm", reason="tqdm is not installed: the progress bar test was skipped")
    doie.train("pointmaze", "doie", 0, out=tmp_path, settings=TINY, episodes=3)
    err = capsys.readouterr().err
    assert "pointmaze / doie / seed 0" in err and "3/3" in err, err
