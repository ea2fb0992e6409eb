"""benchmarks/keep_runs.py: what it copies, and that it keeps what the destination already holds."""
import gzip

from benchmarks.keep_runs import keep_runs


def test_finished_runs_are_kept_and_earlier_commands_stay(tmp_path):
    sweep, dest = tmp_path / "sweep", tmp_path / "dest"
    for name, finished in (("a/seed0", True), ("b/seed0", False)):
        run = sweep / name
        run.mkdir(parents=True)
        (run / "eval.csv").write_text("episode,return\n0,1.0\n")
        (run / "train.csv").write_text("episode,return\n1,2.0\n")
        (run / "app.log").write_text("log")
        if finished:
            (run / "finished.json").write_text("{}")
    (sweep / "commands.txt").write_text("new command\nshared command\n")
    dest.mkdir()
    (dest / "commands.txt").write_text("earlier command\nshared command\n")

    assert keep_runs(sweep, dest) == [dest / "a/seed0"]
    kept = sorted(p.name for p in (dest / "a/seed0").iterdir())
    assert kept == ["eval.csv", "finished.json", "train.csv.gz"]
    assert gzip.decompress((dest / "a/seed0/train.csv.gz").read_bytes()) == b"episode,return\n1,2.0\n"
    assert not (dest / "b").exists()  # unfinished
    assert (dest / "commands.txt").read_text() == "earlier command\nshared command\nnew command\n"
    assert keep_runs(sweep, dest) == []  # again: nothing new, no line twice
    assert (dest / "commands.txt").read_text() == "earlier command\nshared command\nnew command\n"


def test_new_commands_start_on_their_own_line_after_a_file_without_a_final_newline(tmp_path):
    sweep, dest = tmp_path / "sweep", tmp_path / "kept"
    sweep.mkdir()
    dest.mkdir()
    (sweep / "commands.txt").write_text("new command\n")
    (dest / "commands.txt").write_text("earlier command")
    keep_runs(sweep, dest)
    assert (dest / "commands.txt").read_text() == "earlier command\nnew command\n"
